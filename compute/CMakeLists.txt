# The compute library. No DDS in here.
#   laof_compute  nn (learning core), methods (models, trainer), io (files, run logs, JSON,
#                 SHA-256, rates), sys (allocator setting, stop signals, child processes), bench
#   laof_envs / laof_data / laof_flow / laof_jobs  (compute/envs, data, flow, jobs) each have
#   their own CMakeLists.txt and library target, added when present.
file(GLOB_RECURSE LAOF_COMPUTE_SOURCES CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/nn/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/methods/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/io/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/sys/*.cpp)
find_package(nlohmann_json 3.11 CONFIG REQUIRED)  # io/json.h: every JSON file and line
find_package(OpenSSL REQUIRED COMPONENTS Crypto)   # io/sha256.cpp: SHA-256 through EVP
add_library(laof_compute STATIC ${LAOF_COMPUTE_SOURCES})
target_include_directories(laof_compute PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(laof_compute PUBLIC laof_options laof_proto Eigen3::Eigen spdlog::spdlog
                                          nlohmann_json::nlohmann_json Threads::Threads
                                   PRIVATE OpenSSL::Crypto)

foreach(area envs data flow jobs features)
  add_subdirectory(${area})
endforeach()
