# laof_features: frozen image encoders (issue 18). An ONNX encoder, run through OpenCV's dnn
# module, turns every frame and flow image of a dataset into patch features stored next to it;
# the project writes its own small encoders in the ONNX format (for the tests and the demo)
# with the format's protobuf schema from Debian's libonnx-dev, compiled here (no ONNX library
# is linked). No DDS in here.
find_package(OpenCV REQUIRED COMPONENTS core dnn)
find_file(LAOF_ONNX_PROTO onnx.proto PATHS /usr/include/onnx NO_DEFAULT_PATH REQUIRED)
# protoc runs on a copy in the build tree, so its outputs land next to it.
set(LAOF_ONNX_SCHEMA_DIR ${CMAKE_CURRENT_BINARY_DIR}/onnx_schema)
configure_file(${LAOF_ONNX_PROTO} ${LAOF_ONNX_SCHEMA_DIR}/onnx.proto COPYONLY)
add_custom_command(
  OUTPUT ${LAOF_ONNX_SCHEMA_DIR}/onnx.pb.cc ${LAOF_ONNX_SCHEMA_DIR}/onnx.pb.h
  COMMAND protobuf::protoc --cpp_out ${LAOF_ONNX_SCHEMA_DIR} -I ${LAOF_ONNX_SCHEMA_DIR}
          ${LAOF_ONNX_SCHEMA_DIR}/onnx.proto
  DEPENDS ${LAOF_ONNX_SCHEMA_DIR}/onnx.proto
  COMMENT "protoc: the ONNX schema")
add_library(laof_onnx_proto STATIC ${LAOF_ONNX_SCHEMA_DIR}/onnx.pb.cc)
target_include_directories(laof_onnx_proto SYSTEM PUBLIC ${LAOF_ONNX_SCHEMA_DIR})
target_link_libraries(laof_onnx_proto PUBLIC protobuf::libprotobuf)
set_target_properties(laof_onnx_proto PROPERTIES UNITY_BUILD OFF)

file(GLOB LAOF_FEATURES_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(laof_features STATIC ${LAOF_FEATURES_SOURCES})
target_include_directories(laof_features PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_include_directories(laof_features SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(laof_features PUBLIC laof_compute laof_data ${OpenCV_LIBS}
                      PRIVATE laof_onnx_proto)
