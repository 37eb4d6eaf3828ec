# DDS Security and limits tests (issue 8): multi-process pools on loopback
# (deploy/dds/loopback.xml), secured with the identities of deploy/security/make-pki.sh, each
# test on its own domain (20-99) and partition; laof_rogue plays the intruder.
add_executable(laof_rogue rogue.cpp)
target_link_libraries(laof_rogue PRIVATE laof_transport)

add_executable(laof_security_tests pool.cpp security_test.cpp flood_test.cpp identity_test.cpp
                                   ${CMAKE_SOURCE_DIR}/tests/common/service_checks.cpp)
target_link_libraries(laof_security_tests PRIVATE laof_transport GTest::gtest GTest::gtest_main)
target_compile_definitions(laof_security_tests PRIVATE
  LAOF_COORDINATOR_BIN="$<TARGET_FILE:laof-coordinator>"
  LAOF_WORKER_BIN="$<TARGET_FILE:laof-worker>"
  LAOF_CLIENT_BIN="$<TARGET_FILE:laof>"
  LAOF_ROGUE_BIN="$<TARGET_FILE:laof_rogue>"
  LAOF_MAKE_PKI="${CMAKE_SOURCE_DIR}/deploy/security/make-pki.sh"
  LAOF_DDS_CONFIG="${CMAKE_SOURCE_DIR}/deploy/dds/loopback.xml"
  LAOF_TEST_JOBS="${CMAKE_SOURCE_DIR}/tests/service/jobs")
add_dependencies(laof_security_tests laof-coordinator laof-worker laof laof_rogue)
# Multi-process tests on two cores: one at a time, like the service's cluster tests.
gtest_discover_tests(laof_security_tests DISCOVERY_TIMEOUT 60
                     PROPERTIES TIMEOUT 180 RUN_SERIAL TRUE LABELS security)
