# libFuzzer binaries fuzz_<target>, built with clang by tests/fuzz/CMakeLists.txt. The code
# under test (the readers and validators) is compiled here with coverage, ASan and UBSan; the
# rest of laof is linked from the parent build (its objects are only used where nothing here
# defines the symbol first).
cmake_minimum_required(VERSION 3.25)
project(laof_fuzzers LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
include(${LAOF_PARENT})

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(spdlog REQUIRED)
find_package(Protobuf REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(OpenCV REQUIRED)
find_package(CycloneDDS REQUIRED)

set(san -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
set(fuzz_dir ${CMAKE_CURRENT_SOURCE_DIR}/..)
set(src ${LAOF_SOURCE_DIR})
# The same definitions and -march as the parent: Eigen's alignment changes struct layouts.
set(defs EIGEN_DONT_PARALLELIZE EIGEN_MPL2_ONLY H5_USE_110_API)
set(arch)
if(LAOF_NATIVE)
  set(arch -march=native)
elseif(NOT "${LAOF_MARCH}" STREQUAL "")
  set(arch -march=${LAOF_MARCH})
endif()
# Our own fuzz code is held to the project's warnings; the readers under test are other
# areas' code, whose clang-only warnings must not break this build.
set(warn -Wall -Wextra -Wpedantic -Wshadow -Werror)

# Each of these files is kept out of the parent's unity batches (tests/fuzz/CMakeLists.txt).
set(under_test_job_spec ${src}/compute/jobs/job_spec.cpp)
set(under_test_trajectory ${src}/compute/data/trajectory_read.cpp ${src}/compute/data/h5.cpp)
set(under_test_trajectory_raw ${under_test_trajectory})
set(under_test_checkpoint ${src}/compute/nn/safetensors.cpp ${src}/compute/nn/checkpoint.cpp)
set(under_test_wire ${src}/server/transport/wire.cpp)

# The target functions, compiled once; every binary has all of them (they share helpers) and
# its entry.cpp picks one.
file(GLOB targets ${fuzz_dir}/targets/*.cpp)
add_library(fuzz_targets OBJECT ${targets})
target_compile_options(fuzz_targets PRIVATE ${warn})
set(all_fuzz_targets job_spec trajectory trajectory_raw checkpoint wire)
foreach(t fuzz_targets ${all_fuzz_targets})
  set(tgt fuzz_${t})
  if(t STREQUAL "fuzz_targets")
    set(tgt fuzz_targets)
  else()
    add_executable(${tgt} ${fuzz_dir}/entry.cpp ${under_test_${t}})
    set_source_files_properties(${fuzz_dir}/entry.cpp TARGET_DIRECTORY ${tgt}
                                PROPERTIES COMPILE_OPTIONS "${warn}")
    target_link_libraries(${tgt} PRIVATE fuzz_targets)
    target_compile_definitions(${tgt} PRIVATE LAOF_FUZZ_TARGET=${t})
  endif()
  target_compile_definitions(${tgt} PRIVATE ${defs})
  target_compile_options(${tgt} PRIVATE ${san} ${arch} -fno-omit-frame-pointer)
  target_link_options(${tgt} PRIVATE ${san})
  target_include_directories(${tgt} PRIVATE ${fuzz_dir} ${src}/compute ${src}/server
                                               ${LAOF_PARENT_INCLUDES})
  target_include_directories(${tgt} SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
  target_link_libraries(${tgt} PRIVATE -Wl,--start-group ${LAOF_PARENT_LIBS}
                                          -Wl,--end-group Eigen3::Eigen spdlog::spdlog
                                          protobuf::libprotobuf ${HDF5_C_LIBRARIES}
                                          ${OpenCV_LIBS} CycloneDDS::ddsc Threads::Threads
                                          ${LAOF_PARENT_SYSTEM_LIBS})
endforeach()
