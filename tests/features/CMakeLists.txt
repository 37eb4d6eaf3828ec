find_package(HDF5 REQUIRED COMPONENTS C)
file(GLOB LAOF_FEATURES_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(laof_features_tests ${LAOF_FEATURES_TEST_SOURCES})
# The datasets are written with tests/data's helpers (HDF5 C API).
target_include_directories(laof_features_tests PRIVATE ${CMAKE_SOURCE_DIR}/tests/data)
target_include_directories(laof_features_tests SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_compile_definitions(laof_features_tests PRIVATE ${HDF5_DEFINITIONS} H5_USE_110_API)
target_link_libraries(laof_features_tests PRIVATE laof_features ${HDF5_C_LIBRARIES} GTest::gtest
                                                  GTest::gtest_main)
gtest_discover_tests(laof_features_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
