# The compute library: nn (and later envs, flow, data, methods). No DDS in here.
file(GLOB_RECURSE LAOF_COMPUTE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(laof_compute STATIC ${LAOF_COMPUTE_SOURCES})
target_include_directories(laof_compute PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(laof_compute PUBLIC laof_options laof_proto Eigen3::Eigen spdlog::spdlog
                                          Threads::Threads)
