# The `laof` command line: local commands (bench, demo, ...) and, later, the DDS client.
file(GLOB LAOF_CLIENT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(laof ${LAOF_CLIENT_SOURCES})
target_link_libraries(laof PRIVATE laof_compute)
