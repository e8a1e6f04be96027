# vx_proto: the wire protocol (voxcast.proto, package voxcast.v1) and its framing (wire.h), shared by
# the server, the client library and the fuzz target. Also finds the transport and codec libraries
# for common/src/net and server/ (ZeroMQ, libjpeg-turbo, zstd).
find_package(Protobuf REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(VX_ZMQ REQUIRED IMPORTED_TARGET GLOBAL libzmq)
pkg_check_modules(VX_TURBOJPEG REQUIRED IMPORTED_TARGET GLOBAL libturbojpeg)
pkg_check_modules(VX_ZSTD REQUIRED IMPORTED_TARGET GLOBAL libzstd)
find_path(CPPZMQ_INCLUDE_DIR zmq.hpp REQUIRED)

set(_proto ${CMAKE_CURRENT_SOURCE_DIR}/voxcast.proto)
set(_gen ${CMAKE_CURRENT_BINARY_DIR}/voxcast.pb.cc ${CMAKE_CURRENT_BINARY_DIR}/voxcast.pb.h)
add_custom_command(OUTPUT ${_gen}
  COMMAND protobuf::protoc --cpp_out=${CMAKE_CURRENT_BINARY_DIR} -I${CMAKE_CURRENT_SOURCE_DIR} ${_proto}
  DEPENDS ${_proto} protobuf::protoc
  COMMENT "protoc voxcast.proto" VERBATIM)

add_library(vx_proto STATIC ${CMAKE_CURRENT_BINARY_DIR}/voxcast.pb.cc wire.cpp)
# Generated code is not ours to keep warning-free: its directory is a system include.
target_include_directories(vx_proto SYSTEM PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_include_directories(vx_proto PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/common/include)
target_link_libraries(vx_proto PUBLIC protobuf::libprotobuf)
set_source_files_properties(wire.cpp PROPERTIES COMPILE_OPTIONS
  "-Wall;-Wextra;-Wpedantic;-Wshadow;-Wconversion;-Wno-sign-conversion;$<$<BOOL:${VOXCAST_WARNINGS_AS_ERRORS}>:-Werror>")
