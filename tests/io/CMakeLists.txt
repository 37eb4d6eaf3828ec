file(GLOB LAOF_IO_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(laof_io_tests ${LAOF_IO_TEST_SOURCES})
target_link_libraries(laof_io_tests PRIVATE laof_compute GTest::gtest GTest::gtest_main)
gtest_discover_tests(laof_io_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
