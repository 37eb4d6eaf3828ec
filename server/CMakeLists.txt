# laof_service: code shared by the coordinator, the workers, the client and the tests
# (DDS handles, wire types, journal, scheduling, reduction, SHA-256); job specs and training
# runs come from compute/jobs (laof_jobs).
find_package(CycloneDDS REQUIRED)
# CLI11: the command-line options every program shares (service/service_options.h).
find_package(CLI11 CONFIG REQUIRED)
file(GLOB LAOF_SERVICE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/service/*.cpp)
add_library(laof_service STATIC ${LAOF_SERVICE_SOURCES})
target_include_directories(laof_service PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(laof_service PUBLIC laof_jobs laof_wire CycloneDDS::ddsc CLI11::CLI11)

# The coordinator.
file(GLOB LAOF_COORDINATOR_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/coordinator/*.cpp)
add_executable(laof-coordinator ${LAOF_COORDINATOR_SOURCES})
target_link_libraries(laof-coordinator PRIVATE laof_service)
