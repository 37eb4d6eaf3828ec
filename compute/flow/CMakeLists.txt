# laof_flow: optical-flow pseudo-labels (issue 4). Estimators, the paper's flow-to-RGB,
# object-centric masks, quality metrics, the PNG strip and the dataset flow job.
# OpenCV runs single-threaded inside this library (see flow/opencv_threads.h).
find_package(OpenCV REQUIRED COMPONENTS core imgproc video optflow imgcodecs)

file(GLOB LAOF_FLOW_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(laof_flow STATIC ${LAOF_FLOW_SOURCES})
# flow_to_rgb's per-pixel pass vectorises only when GCC may assume that sqrt sets no errno and
# that floating-point operations do not trap. Neither flag changes any IEEE result (unlike
# -ffast-math), so the colours stay bit-exact (tests/flow/test_flow_rgb.cpp checks them).
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/flow_rgb.cpp PROPERTIES
                            COMPILE_OPTIONS "-fno-math-errno;-fno-trapping-math")
target_include_directories(laof_flow SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
# The dataset job (job.cpp, part.cpp, flow_file.cpp) reads and writes HDF5 datasets
# (laof_data) and replays renders (laof_envs).
find_package(HDF5 REQUIRED COMPONENTS C)
target_include_directories(laof_flow SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_compile_definitions(laof_flow PRIVATE ${HDF5_DEFINITIONS} H5_USE_110_API)
target_link_libraries(laof_flow PUBLIC laof_compute laof_data laof_envs ${OpenCV_LIBS}
                      PRIVATE ${HDF5_C_LIBRARIES})
# The job inflates obs_render chunks itself (flow_file.h): with libdeflate when present (on
# Debian 12 it comes with OpenCV's dependencies, libtiff-dev), else with zlib.
find_path(LAOF_LIBDEFLATE_INCLUDE libdeflate.h)
find_library(LAOF_LIBDEFLATE_LIBRARY deflate)
if(LAOF_LIBDEFLATE_INCLUDE AND LAOF_LIBDEFLATE_LIBRARY)
  target_include_directories(laof_flow SYSTEM PRIVATE ${LAOF_LIBDEFLATE_INCLUDE})
  target_link_libraries(laof_flow PRIVATE ${LAOF_LIBDEFLATE_LIBRARY})
  target_compile_definitions(laof_flow PRIVATE LAOF_FLOW_HAVE_LIBDEFLATE=1)
else()
  find_package(ZLIB REQUIRED)
  target_link_libraries(laof_flow PRIVATE ZLIB::ZLIB)
endif()
