# server/ has the service's roles (workers/ has the worker):
#   transport/    laof_transport: what the coordinator, the workers and the clients share to talk
#                 over DDS: participant and entity owners, topics and QoS, wire types and their
#                 conversion and validation, enum texts, task ids, job details, the shard-ordered
#                 reducer (the coordinator's and the range owners'), the client session,
#                 the programs' common options
#   coordinator/  laof_coordinator (journal, scheduler, admission, job drivers, cost
#                 model) and the laof-coordinator program (main.cpp)
# Job specs, tasks and training runs are DDS-free and come from compute/ (laof_jobs).
find_package(CycloneDDS REQUIRED)
# CLI11: the command-line options every program shares (transport/service_options.h).
find_package(CLI11 CONFIG REQUIRED)
file(GLOB LAOF_TRANSPORT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/transport/*.cpp)
add_library(laof_transport STATIC ${LAOF_TRANSPORT_SOURCES})
target_include_directories(laof_transport PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(laof_transport PUBLIC laof_jobs laof_wire CycloneDDS::ddsc CLI11::CLI11)

# The coordinator: a library (unit-tested) and its program.
file(GLOB LAOF_COORDINATOR_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/coordinator/*.cpp)
list(FILTER LAOF_COORDINATOR_SOURCES EXCLUDE REGEX "/main\\.cpp$")
add_library(laof_coordinator STATIC ${LAOF_COORDINATOR_SOURCES})
target_link_libraries(laof_coordinator PUBLIC laof_transport)
add_executable(laof-coordinator ${CMAKE_CURRENT_SOURCE_DIR}/coordinator/main.cpp)
target_link_libraries(laof-coordinator PRIVATE laof_coordinator)
