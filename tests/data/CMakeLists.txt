find_package(HDF5 REQUIRED COMPONENTS C)
file(GLOB LAOF_DATA_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(laof_data_tests ${LAOF_DATA_TEST_SOURCES})
# The tests write files with the HDF5 C API directly (the paper's layout, corrupt files).
target_include_directories(laof_data_tests SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_compile_definitions(laof_data_tests PRIVATE ${HDF5_DEFINITIONS} H5_USE_110_API)
target_link_libraries(laof_data_tests PRIVATE laof_data ${HDF5_C_LIBRARIES} GTest::gtest GTest::gtest_main)
gtest_discover_tests(laof_data_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
