# laof-worker: takes tasks from the coordinator and runs them with the compute library. The
# worker's parts are a library (laof_worker) so that the service's unit tests reach them
# without DDS (range_owner.h).
file(GLOB LAOF_WORKER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER LAOF_WORKER_SOURCES EXCLUDE REGEX "/main\\.cpp$")
add_library(laof_worker STATIC ${LAOF_WORKER_SOURCES})
target_include_directories(laof_worker PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(laof_worker PUBLIC laof_transport)
add_executable(laof-worker ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp)
target_link_libraries(laof-worker PRIVATE laof_worker)
