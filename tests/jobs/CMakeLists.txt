find_package(HDF5 REQUIRED COMPONENTS C)
file(GLOB LAOF_JOBS_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(laof_jobs_tests ${LAOF_JOBS_TEST_SOURCES})
# test_paper_data writes the authors' layout with the HDF5 C API (tests/data's helpers).
target_include_directories(laof_jobs_tests PRIVATE ${CMAKE_SOURCE_DIR}/tests/data)
target_include_directories(laof_jobs_tests SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_compile_definitions(laof_jobs_tests PRIVATE ${HDF5_DEFINITIONS} H5_USE_110_API)
target_link_libraries(laof_jobs_tests PRIVATE laof_jobs ${HDF5_C_LIBRARIES} GTest::gtest GTest::gtest_main)
target_compile_definitions(laof_jobs_tests PRIVATE
  LAOF_EXAMPLE_JOBS="${CMAKE_SOURCE_DIR}/deploy/jobs")
gtest_discover_tests(laof_jobs_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
