# compute/methods: the latent-action model and its methods, the trainer, probes, CCA, codebook use.
file(GLOB LAOF_METHODS_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(laof_methods_tests ${LAOF_METHODS_TEST_SOURCES}
                                  ${CMAKE_SOURCE_DIR}/tests/common/gradcheck.cpp)
target_link_libraries(laof_methods_tests PRIVATE laof_compute GTest::gtest GTest::gtest_main)
gtest_discover_tests(laof_methods_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
