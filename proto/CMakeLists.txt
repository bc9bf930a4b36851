# knitd_proto: the public API (knitd/v1/knitd.proto) compiled with protoc and
# grpc_cpp_plugin into one static library. Only server/, workers/' remote
# client and knitctl's remote commands include the generated headers.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_program(KNITD_GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)

set(_proto ${CMAKE_CURRENT_SOURCE_DIR}/knitd/v1/knitd.proto)
set(_out ${CMAKE_CURRENT_BINARY_DIR}/gen)
set(_gen ${_out}/knitd/v1/knitd.pb.cc ${_out}/knitd/v1/knitd.pb.h
         ${_out}/knitd/v1/knitd.grpc.pb.cc ${_out}/knitd/v1/knitd.grpc.pb.h)
add_custom_command(
  OUTPUT ${_gen}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${_out}
  COMMAND protobuf::protoc --proto_path=${CMAKE_CURRENT_SOURCE_DIR} --cpp_out=${_out} --grpc_out=${_out}
          --plugin=protoc-gen-grpc=${KNITD_GRPC_CPP_PLUGIN} ${_proto}
  DEPENDS ${_proto}
  COMMENT "Generating knitd/v1 protobuf and gRPC code"
  VERBATIM)

add_library(knitd_proto STATIC ${_gen})
# Generated code: not ours to warn about.
target_compile_options(knitd_proto PRIVATE -w)
target_include_directories(knitd_proto SYSTEM PUBLIC ${_out})
target_link_libraries(knitd_proto PUBLIC gRPC::grpc++ protobuf::libprotobuf)
