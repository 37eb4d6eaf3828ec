# laof_jobs: job specs and whole training jobs (all three stages) on top of the compute
# libraries. `laof train` runs them in one process; the service builds the same TrainingRun
# from the same spec. No DDS in here.
file(GLOB LAOF_JOBS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(laof_jobs STATIC ${LAOF_JOBS_SOURCES})
target_include_directories(laof_jobs PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(laof_jobs PUBLIC laof_compute laof_data laof_envs laof_flow laof_features)
