# Persisted and user-written types (job specs, checkpoint metadata, results).
file(GLOB LAOF_PROTO_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/laof/*.proto)
add_library(laof_proto STATIC ${LAOF_PROTO_FILES})
protobuf_generate(TARGET laof_proto LANGUAGES cpp IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
target_include_directories(laof_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(laof_proto PUBLIC protobuf::libprotobuf)
# protoc's .pb.cc files each define the same file-local tables: never batch them (unity build).
set_target_properties(laof_proto PROPERTIES UNITY_BUILD OFF)
