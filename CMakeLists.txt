cmake_minimum_required(VERSION 3.25)
# C is needed for the code idlc generates from idl/ (see deploy notes in README).
project(laof VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(LAOF_NATIVE "Compile for the host CPU (-march=native)" ON)
# With LAOF_NATIVE OFF: the CPU level to compile for (-march=<value>, e.g. x86-64-v3 for a pool
# of mixed AVX2 hosts, the `portable` preset); empty: the compiler's default (x86-64).
set(LAOF_MARCH "" CACHE STRING "-march value when LAOF_NATIVE is OFF (e.g. x86-64-v3)")
option(LAOF_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(LAOF_WERROR "Treat warnings as errors" ON)
# Unity build of the programs' libraries (not the tests): CMake compiles up to 8 source files
# of a target as one translation unit, so the headers they share (Eigen, OpenCV, protobuf,
# CLI11, spdlog) are compiled once per batch; the first build of the demo takes about half the
# CPU. File-local names must therefore be distinct within a target (DEVELOPERS.md).
option(LAOF_UNITY "Compile the programs' sources in batches (unity build)" ON)

set(LAOF_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wold-style-cast
    -Wcast-align -Woverloaded-virtual -Wnull-dereference -Wformat=2)
# GCC 12 reports false 'maybe-uninitialized' positives inside avx512fintrin.h when inlining
# Eigen's AVX-512 kernels; the warning is not actionable in our code.
# With the sanitizers' instrumentation it also reports `_mm512_undefined_pd()` (uninitialised
# by design) inside Eigen's AVX-512 transposes as 'used uninitialized'.
# And -Wrestrict on ordinary std::string concatenation (GCC bug 105329).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  list(APPEND LAOF_WARNINGS -Wno-maybe-uninitialized -Wno-restrict)
  if(LAOF_SANITIZE)
    list(APPEND LAOF_WARNINGS -Wno-uninitialized)
  endif()
endif()
if(LAOF_WERROR)
  list(APPEND LAOF_WARNINGS -Werror)
endif()

add_library(laof_options INTERFACE)
target_compile_options(laof_options INTERFACE $<$<COMPILE_LANGUAGE:CXX>:${LAOF_WARNINGS}>)
if(LAOF_NATIVE)
  if(NOT LAOF_MARCH STREQUAL "")
    message(FATAL_ERROR "LAOF_MARCH=${LAOF_MARCH} needs LAOF_NATIVE=OFF (native wins otherwise)")
  endif()
  target_compile_options(laof_options INTERFACE -march=native)
elseif(NOT LAOF_MARCH STREQUAL "")
  target_compile_options(laof_options INTERFACE -march=${LAOF_MARCH})
endif()
if(LAOF_SANITIZE)
  target_compile_options(laof_options INTERFACE -fsanitize=address,undefined
                         -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(laof_options INTERFACE -fsanitize=address,undefined)
endif()
# Eigen's GEMM stays single-threaded: parallelism comes from micro-shards (DEVELOPERS.md).
target_compile_definitions(laof_options INTERFACE EIGEN_DONT_PARALLELIZE EIGEN_MPL2_ONLY)

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(spdlog REQUIRED)
find_package(Protobuf REQUIRED)

set(CMAKE_UNITY_BUILD ${LAOF_UNITY})
add_subdirectory(proto)
add_subdirectory(compute)
# The service (issue 6): wire types, coordinator and worker.
add_subdirectory(idl)
add_subdirectory(server)
add_subdirectory(workers)
add_subdirectory(client)
set(CMAKE_UNITY_BUILD OFF)  # the tests: one translation unit per file, quick to rebuild

include(CTest)
if(BUILD_TESTING)
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
