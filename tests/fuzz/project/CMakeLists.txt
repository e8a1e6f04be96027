# The libFuzzer build of the request decoder (tests/fuzz): configured by the main build with clang as
# its compiler. The fuzzed code (framing, validation, generated protobuf) is compiled here with
# -fsanitize=fuzzer,address,undefined; the renderer's validation and the TF model come from the main
# build's static libraries (VX_LINK_LIBS).
cmake_minimum_required(VERSION 3.25)
project(VoxcastFuzz LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(Protobuf REQUIRED)
find_package(Threads REQUIRED)
set(flags -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -g -O1)
add_executable(vx_fuzz_request
  ${VX_ROOT}/tests/fuzz/fuzz_request.cpp
  ${VX_ROOT}/common/proto/wire.cpp
  ${VX_ROOT}/server/src/validate.cpp
  ${VX_PROTO_GEN_DIR}/voxcast.pb.cc)
target_include_directories(vx_fuzz_request PRIVATE
  ${VX_ROOT}/tests/fuzz ${VX_ROOT}/common/proto ${VX_ROOT}/server/src ${VX_ROOT}/common/include
  ${VX_ROOT}/kernels/include ${VX_PROTO_GEN_DIR})
target_compile_options(vx_fuzz_request PRIVATE ${flags})
target_link_options(vx_fuzz_request PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_libraries(vx_fuzz_request PRIVATE ${VX_LINK_LIBS} protobuf::libprotobuf Threads::Threads)
