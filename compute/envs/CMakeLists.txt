# laof_envs: the benchmark environments (fish, chase, leap, heist, reach) with exact ground
# truth, policies and rollouts, and dataset generation (writes through laof_data).
find_package(OpenCV REQUIRED COMPONENTS core imgproc)
file(GLOB LAOF_ENVS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(laof_envs STATIC ${LAOF_ENVS_SOURCES})
target_link_libraries(laof_envs PUBLIC laof_compute opencv_core opencv_imgproc)
target_link_libraries(laof_envs PUBLIC laof_data)
