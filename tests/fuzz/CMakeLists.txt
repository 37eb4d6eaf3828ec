# Fuzzing (issue 8). Two parts:
#  - laof_fuzz_regression_tests (always): replays every input under corpus/<target>/ through
#    the fuzz targets (targets/*.cpp), built with the project's compiler.
#  - libFuzzer binaries (when clang++ with -fsanitize=fuzzer works): libfuzzer/ is a small
#    CMake project built with clang as an external project; it compiles the readers under test
#    with coverage, ASan and UBSan and links the rest of laof from this build. The ctest tests
#    fuzz.<target> run each binary for LAOF_FUZZ_SECONDS (20 s) from the checked-in corpus; a
#    crash fails the test and leaves the input in build/tests/fuzz/crashes/<target>/.
#    Without clang, the test fuzz.NOT_RUN is reported as skipped (ctest lists it under
#    "did not run") instead of passing.
file(GLOB LAOF_FUZZ_TARGET_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/targets/*.cpp)
add_executable(laof_fuzz_regression_tests regression_test.cpp ${LAOF_FUZZ_TARGET_SOURCES})
target_include_directories(laof_fuzz_regression_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(laof_fuzz_regression_tests PRIVATE laof_coordinator GTest::gtest
                                                         GTest::gtest_main)
target_compile_definitions(laof_fuzz_regression_tests PRIVATE
                           LAOF_FUZZ_CORPUS="${CMAKE_CURRENT_SOURCE_DIR}/corpus" H5_USE_110_API)
find_package(HDF5 REQUIRED COMPONENTS C)  # targets/trajectory.cpp writes files with the C API
target_include_directories(laof_fuzz_regression_tests SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(laof_fuzz_regression_tests PRIVATE ${HDF5_C_LIBRARIES})
# Under the sanitizer build: malloc may fail as it does without ASan (libhdf5 checks for that
# on corrupt sizes), and libhdf5's own leaks are suppressed (lsan.supp).
gtest_discover_tests(laof_fuzz_regression_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120
  ENVIRONMENT "ASAN_OPTIONS=allocator_may_return_null=1;LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/lsan.supp")

# The seed writer (a tool, run by hand after a format change) and the check that the checked-in
# seeds are what it writes now: byte for byte where the writer is deterministic (job specs,
# structured trajectory and wire inputs); by name for the checkpoint and HDF5 files, whose
# bytes carry times.
add_executable(laof_fuzz_seeds write_seeds.cpp ${LAOF_FUZZ_TARGET_SOURCES})
target_include_directories(laof_fuzz_seeds PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(laof_fuzz_seeds SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_compile_definitions(laof_fuzz_seeds PRIVATE
                           LAOF_FUZZ_CORPUS="${CMAKE_CURRENT_SOURCE_DIR}/corpus" H5_USE_110_API)
target_link_libraries(laof_fuzz_seeds PRIVATE laof_coordinator ${HDF5_C_LIBRARIES})
add_test(NAME fuzz.seeds_are_current
         COMMAND sh -c "d='${CMAKE_CURRENT_BINARY_DIR}/seeds-now' && rm -rf \"$d\" && '$<TARGET_FILE:laof_fuzz_seeds>' \"$d\" >/dev/null && c='${CMAKE_CURRENT_SOURCE_DIR}/corpus' && n=0 && for f in \"$d\"/*/seed-*; do t=\${f#$d/}; n=$((n+1)); test -f \"$c/$t\" || { echo \"missing in the corpus: $t (run laof_fuzz_seeds)\"; exit 1; }; case $t in checkpoint/*|trajectory_raw/*) ;; *) cmp -s \"$f\" \"$c/$t\" || { echo \"stale seed: $t (run laof_fuzz_seeds)\"; exit 1; } ;; esac; done && test $n -ge 16 && echo \"$n seeds current\"")
set_tests_properties(fuzz.seeds_are_current PROPERTIES TIMEOUT 60)

set(LAOF_FUZZ_SECONDS 20 CACHE STRING "Seconds each fuzz.<target> ctest test fuzzes")
# Run by ctest; trajectory_raw is built too, for longer runs by hand (README).
set(LAOF_FUZZ_TARGETS job_spec trajectory checkpoint wire)

# Does clang build a libFuzzer binary here? (Not with the GCC sanitizer build: two ASan
# runtimes cannot be linked together.)
set(LAOF_FUZZ_WHY "")
find_program(LAOF_FUZZ_CLANGXX NAMES clang++ clang++-14 clang++-15 clang++-16)
if(LAOF_SANITIZE)
  set(LAOF_FUZZ_WHY "this is a LAOF_SANITIZE build (the GCC ASan runtime)")
elseif(NOT LAOF_FUZZ_CLANGXX)
  set(LAOF_FUZZ_WHY "clang++ not found (deploy/install-deps.sh installs clang)")
else()
  set(probe ${CMAKE_CURRENT_BINARY_DIR}/probe)
  file(MAKE_DIRECTORY ${probe})
  file(WRITE ${probe}/probe.cpp
       "#include <cstddef>\n#include <cstdint>\nextern \"C\" int LLVMFuzzerTestOneInput("
       "const uint8_t*, size_t) { return 0; }\n")
  execute_process(COMMAND ${LAOF_FUZZ_CLANGXX} -fsanitize=fuzzer,address,undefined
                          ${probe}/probe.cpp -o ${probe}/probe
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
  if(NOT rc EQUAL 0)
    set(LAOF_FUZZ_WHY "${LAOF_FUZZ_CLANGXX} -fsanitize=fuzzer failed (install libclang-rt-dev)")
  endif()
endif()

if(LAOF_FUZZ_WHY)
  message(STATUS "libFuzzer targets: NOT built: ${LAOF_FUZZ_WHY}")
  add_test(NAME fuzz.NOT_RUN COMMAND sh -c "echo \"fuzzing NOT RUN: $0\"; exit 77" "${LAOF_FUZZ_WHY}")
  set_tests_properties(fuzz.NOT_RUN PROPERTIES SKIP_RETURN_CODE 77 LABELS fuzz)
  return()
endif()
message(STATUS "libFuzzer targets: ${LAOF_FUZZ_TARGETS} (with ${LAOF_FUZZ_CLANGXX})")

# What the clang project needs from this build: our static libraries and generated headers.
set(libs)
set(lib_targets)
foreach(lib laof_coordinator laof_transport laof_jobs laof_features laof_onnx_proto laof_flow laof_data
            laof_envs laof_compute laof_proto
            laof_wire)
  if(TARGET ${lib})
    list(APPEND libs "$<TARGET_FILE:${lib}>")
    list(APPEND lib_targets ${lib})
  endif()
endforeach()
# The fuzzed readers (libfuzzer/CMakeLists.txt: under_test_*) are compiled again there,
# instrumented, and replace their objects in our libraries: those objects must hold only that
# file, so the unity build leaves these files out of its batches.
foreach(pair laof_jobs:compute/jobs/job_spec.cpp laof_data:compute/data/trajectory_read.cpp
             laof_data:compute/data/h5.cpp laof_compute:compute/nn/safetensors.cpp
             laof_compute:compute/nn/checkpoint.cpp laof_transport:server/transport/wire.cpp)
  string(REPLACE ":" ";" pair "${pair}")
  list(GET pair 0 lib)
  list(GET pair 1 file)
  set_source_files_properties(${CMAKE_SOURCE_DIR}/${file} TARGET_DIRECTORY ${lib}
                              PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
endforeach()
# The flow library's inflater (compute/flow/CMakeLists.txt): libdeflate, else zlib.
if(LAOF_LIBDEFLATE_INCLUDE AND LAOF_LIBDEFLATE_LIBRARY)
  set(inflate_lib ${LAOF_LIBDEFLATE_LIBRARY})
else()
  set(inflate_lib z)
endif()
file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/parent.cmake CONTENT
"set(LAOF_SOURCE_DIR \"${CMAKE_SOURCE_DIR}\")
set(LAOF_PARENT_LIBS \"${libs}\")
set(LAOF_PARENT_SYSTEM_LIBS \"${inflate_lib}\")
set(LAOF_PARENT_INCLUDES \"${CMAKE_BINARY_DIR}/proto;${CMAKE_BINARY_DIR}/idl\")
set(LAOF_NATIVE ${LAOF_NATIVE})
set(LAOF_MARCH \"${LAOF_MARCH}\")
")
include(ExternalProject)
ExternalProject_Add(laof_fuzzers
  SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/libfuzzer
  BINARY_DIR ${CMAKE_CURRENT_BINARY_DIR}/libfuzzer
  CMAKE_ARGS -DCMAKE_CXX_COMPILER=${LAOF_FUZZ_CLANGXX} -DCMAKE_BUILD_TYPE=RelWithDebInfo
             -DLAOF_PARENT=${CMAKE_CURRENT_BINARY_DIR}/parent.cmake -G ${CMAKE_GENERATOR}
  BUILD_ALWAYS ON
  INSTALL_COMMAND ""
  DEPENDS ${lib_targets})

foreach(t ${LAOF_FUZZ_TARGETS})
  add_test(NAME fuzz.${t}
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run-fuzz.sh
                   ${CMAKE_CURRENT_BINARY_DIR}/libfuzzer/fuzz_${t}
                   ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t} ${LAOF_FUZZ_SECONDS}
                   ${CMAKE_CURRENT_BINARY_DIR}/crashes/${t})
  set_tests_properties(fuzz.${t} PROPERTIES TIMEOUT 120 LABELS fuzz)
endforeach()
