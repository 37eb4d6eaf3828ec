file(GLOB LAOF_JOBS_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(laof_jobs_tests ${LAOF_JOBS_TEST_SOURCES})
target_link_libraries(laof_jobs_tests PRIVATE laof_jobs GTest::gtest GTest::gtest_main)
target_compile_definitions(laof_jobs_tests PRIVATE
  LAOF_EXAMPLE_JOBS="${CMAKE_SOURCE_DIR}/deploy/jobs")
gtest_discover_tests(laof_jobs_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
