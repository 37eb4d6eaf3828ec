# laof_flow: optical-flow pseudo-labels (issue 4). Estimators, the paper's flow-to-RGB,
# object-centric masks, quality metrics, the PNG strip and the dataset flow job.
# OpenCV runs single-threaded inside this library (see flow/opencv_threads.h).
find_package(OpenCV REQUIRED COMPONENTS core imgproc video optflow imgcodecs)

file(GLOB LAOF_FLOW_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
# The dataset job (job.cpp, part.cpp) and its HDF5 adapter (flow_file.cpp) need laof_data;
# without it `laof flow extract|eval DIR` report that datasets are not available.
option(LAOF_FLOW_WITH_DATA "laof_flow uses laof_data (HDF5 datasets) when it exists" ON)
if(NOT TARGET laof_data OR NOT LAOF_FLOW_WITH_DATA)
  list(REMOVE_ITEM LAOF_FLOW_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/flow_file.cpp
       ${CMAKE_CURRENT_SOURCE_DIR}/job.cpp)
endif()
add_library(laof_flow STATIC ${LAOF_FLOW_SOURCES})
# flow_to_rgb's per-pixel pass vectorises only when GCC may assume that sqrt sets no errno and
# that floating-point operations do not trap. Neither flag changes any IEEE result (unlike
# -ffast-math), so the colours stay bit-exact (tests/flow/test_flow_rgb.cpp checks them).
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/flow_rgb.cpp PROPERTIES
                            COMPILE_OPTIONS "-fno-math-errno;-fno-trapping-math")
target_include_directories(laof_flow SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(laof_flow PUBLIC laof_compute ${OpenCV_LIBS})
if(TARGET laof_data AND LAOF_FLOW_WITH_DATA)
  find_package(HDF5 REQUIRED COMPONENTS C)
  target_include_directories(laof_flow SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
  target_compile_definitions(laof_flow PRIVATE ${HDF5_DEFINITIONS} H5_USE_110_API)
  target_link_libraries(laof_flow PUBLIC laof_data PRIVATE ${HDF5_C_LIBRARIES})
  target_compile_definitions(laof_flow PUBLIC LAOF_FLOW_HAVE_DATA=1)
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
endif()
option(LAOF_FLOW_WITH_ENVS "laof_flow uses laof_envs (replayed renders) when it exists" ON)
if(TARGET laof_envs AND LAOF_FLOW_WITH_ENVS)
  target_link_libraries(laof_flow PUBLIC laof_envs)
  target_compile_definitions(laof_flow PUBLIC LAOF_FLOW_HAVE_ENVS=1)
endif()
