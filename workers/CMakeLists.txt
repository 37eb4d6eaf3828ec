# laof-worker: takes tasks from the coordinator and runs them with the compute library.
file(GLOB LAOF_WORKER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(laof-worker ${LAOF_WORKER_SOURCES})
target_include_directories(laof-worker PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(laof-worker PRIVATE laof_transport)
