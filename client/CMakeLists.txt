# The `laof` command line: local commands (bench, demo, dataset, flow, train) and the DDS
# client commands. Each command lives in its own cmd_*.cpp and declares its options with CLI11
# (options.h: what they share).
find_package(CLI11 CONFIG REQUIRED)
file(GLOB LAOF_CLIENT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(laof ${LAOF_CLIENT_SOURCES})
target_link_libraries(laof PRIVATE laof_compute laof_envs laof_data laof_flow laof_jobs laof_features
                                   laof_coordinator CLI11::CLI11)
# The demo finds deploy/ (DDS configuration, job specs) in the source tree.
target_compile_definitions(laof PRIVATE LAOF_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
