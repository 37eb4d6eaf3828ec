# DDS wire types: idlc generates C once, compiled into one static library that the service
# library links (linking the idlc target from several libraries would compile it again).
find_package(CycloneDDS REQUIRED)
idlc_generate(TARGET laof_wire_idl FILES ${CMAKE_CURRENT_SOURCE_DIR}/laof_service.idl
              DEFAULT_EXTENSIBILITY final)
add_library(laof_wire STATIC)
# PRIVATE: the generated sources compile here only; consumers get the header directory.
target_link_libraries(laof_wire PRIVATE laof_wire_idl PUBLIC CycloneDDS::ddsc)
target_include_directories(laof_wire PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
# Generated C: our C++ warning set does not apply (it is C), keep the compiler quiet.
target_compile_options(laof_wire PRIVATE -w)
set_target_properties(laof_wire PROPERTIES POSITION_INDEPENDENT_CODE ON)
