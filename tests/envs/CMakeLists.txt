file(GLOB LAOF_ENVS_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(laof_envs_tests ${LAOF_ENVS_TEST_SOURCES})
target_link_libraries(laof_envs_tests PRIVATE laof_envs laof_data GTest::gtest GTest::gtest_main)
gtest_discover_tests(laof_envs_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
