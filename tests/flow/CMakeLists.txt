# laof_flow_tests: flow-to-RGB colours, masks, estimators' accuracy, the flow job.
file(GLOB LAOF_FLOW_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(laof_flow_tests ${LAOF_FLOW_TEST_SOURCES})
target_link_libraries(laof_flow_tests PRIVATE laof_flow GTest::gtest GTest::gtest_main)
gtest_discover_tests(laof_flow_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
