# Service tests. unit/: no DDS (scheduling, reduction order, journal replay, validation,
# job specs). cluster/: multi-process runs of coordinator + workers on loopback
# (deploy/dds/loopback.xml), each test on its own domain and partition, processes started by
# the test and always killed at its end.
file(GLOB LAOF_SERVICE_UNIT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*.cpp)
add_executable(laof_service_unit_tests ${LAOF_SERVICE_UNIT_SOURCES})
target_link_libraries(laof_service_unit_tests PRIVATE laof_coordinator laof_worker GTest::gtest
                                                      GTest::gtest_main)
gtest_discover_tests(laof_service_unit_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)

file(GLOB LAOF_SERVICE_CLUSTER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cluster/*.cpp)
add_executable(laof_service_cluster_tests ${LAOF_SERVICE_CLUSTER_SOURCES}
                                          ${CMAKE_SOURCE_DIR}/tests/common/service_checks.cpp)
target_link_libraries(laof_service_cluster_tests PRIVATE laof_coordinator GTest::gtest
                                                         GTest::gtest_main)
# A library whose constructor starts a thread with SIGTERM unblocked before main (as OpenBLAS's
# pthread build does), LD_PRELOAD'ed into the service's programs by a cluster test.
add_library(laof_test_early_thread SHARED ${CMAKE_CURRENT_SOURCE_DIR}/preload/early_thread.cpp)
target_link_libraries(laof_test_early_thread PRIVATE Threads::Threads)
target_compile_definitions(laof_service_cluster_tests PRIVATE
  LAOF_EARLY_THREAD_LIB="$<TARGET_FILE:laof_test_early_thread>"
  LAOF_COORDINATOR_BIN="$<TARGET_FILE:laof-coordinator>"
  LAOF_WORKER_BIN="$<TARGET_FILE:laof-worker>"
  LAOF_CLIENT_BIN="$<TARGET_FILE:laof>"
  LAOF_DDS_CONFIG="${CMAKE_SOURCE_DIR}/deploy/dds/loopback.xml"
  LAOF_TEST_JOBS="${CMAKE_CURRENT_SOURCE_DIR}/jobs")
# (the `laof` client is built by the default target; the tests run it from its build path)
add_dependencies(laof_service_cluster_tests laof-coordinator laof-worker laof_test_early_thread)
# The cluster tests share two cores with each other: run them one at a time.
gtest_discover_tests(laof_service_cluster_tests DISCOVERY_TIMEOUT 60
                     PROPERTIES TIMEOUT 180 RUN_SERIAL TRUE LABELS service_cluster)
