# laof_data: trajectories in the paper's HDF5 layout, dataset directories with a manifest,
# and the training-window reader. Uses the HDF5 C API only.
find_package(HDF5 REQUIRED COMPONENTS C)
file(GLOB LAOF_DATA_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(laof_data STATIC ${LAOF_DATA_SOURCES})
target_include_directories(laof_data SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_compile_definitions(laof_data PRIVATE ${HDF5_DEFINITIONS} H5_USE_110_API)
target_link_libraries(laof_data PUBLIC laof_compute PRIVATE ${HDF5_C_LIBRARIES})
