# The client's pure helpers, compiled from their sources (the `laof` CLI is one executable).
add_executable(laof_client_tests test_report_plot.cpp ${CMAKE_SOURCE_DIR}/client/report_plot.cpp)
target_include_directories(laof_client_tests PRIVATE ${CMAKE_SOURCE_DIR}/client)
target_link_libraries(laof_client_tests PRIVATE laof_flow GTest::gtest GTest::gtest_main)
gtest_discover_tests(laof_client_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
# The command lines: every command's --help, and errors that name the bad option and value.
foreach(mode help errors)
  add_test(NAME cli.${mode}
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh ${mode} $<TARGET_FILE:laof>
                   $<TARGET_FILE:laof-coordinator> $<TARGET_FILE:laof-worker>)
  set_tests_properties(cli.${mode} PROPERTIES TIMEOUT 60)
endforeach()
