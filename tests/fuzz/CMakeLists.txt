# The fuzz test of message decoding and validation (issue 6): a libFuzzer target built with clang
# (a sub-build, as the main build may use GCC), a seed corpus written from the schema, and a CTest
# that fuzzes for a bounded time. Skipped, with a message, where clang++ is absent at configure time.
set(VOXCAST_FUZZ_SECONDS 20 CACHE STRING "Seconds the fuzz CTest runs libFuzzer")
add_executable(vx_fuzz_write_seeds write_seeds.cpp)
target_link_libraries(vx_fuzz_write_seeds PRIVATE vx_proto vx_warnings)
target_include_directories(vx_fuzz_write_seeds PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
set_target_properties(vx_fuzz_write_seeds PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)

set(_seeds ${CMAKE_BINARY_DIR}/fuzz-corpus/seeds)
add_test(NAME fuzz_write_seeds COMMAND vx_fuzz_write_seeds ${_seeds})
set_tests_properties(fuzz_write_seeds PROPERTIES FIXTURES_SETUP fuzz_seeds)

find_program(VX_CLANGXX NAMES clang++ clang++-16 clang++-15 clang++-14)
set(_fuzzer_rt "")
if(VX_CLANGXX)
  execute_process(COMMAND ${VX_CLANGXX} -print-file-name=libclang_rt.fuzzer-x86_64.a
                  OUTPUT_VARIABLE _fuzzer_rt OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
endif()
# A sanitizer build's libraries carry GCC's sanitizer runtime, which clang's cannot link beside.
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize")
  set(_fuzzer_rt "")
  message(STATUS "fuzz: a sanitizer build (CMAKE_CXX_FLAGS); fuzz_request_decoding will report itself skipped")
endif()
if(VX_CLANGXX AND EXISTS "${_fuzzer_rt}")
  include(ExternalProject)
  ExternalProject_Add(vx_fuzz_build
    SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/project
    BINARY_DIR ${CMAKE_BINARY_DIR}/fuzz-build
    CMAKE_ARGS -DCMAKE_CXX_COMPILER=${VX_CLANGXX} -DCMAKE_BUILD_TYPE=Release -DVX_ROOT=${PROJECT_SOURCE_DIR}
               -DVX_PROTO_GEN_DIR=${PROJECT_BINARY_DIR}/common/proto
               "-DVX_LINK_LIBS=$<TARGET_FILE:vx_kernels>|$<TARGET_FILE:vx_common>"
    LIST_SEPARATOR |
    BUILD_ALWAYS ON
    INSTALL_COMMAND ""
    DEPENDS vx_proto vx_kernels vx_common)
  add_test(NAME fuzz_request_decoding
           COMMAND ${CMAKE_BINARY_DIR}/fuzz-build/vx_fuzz_request -max_total_time=${VOXCAST_FUZZ_SECONDS}
                   -timeout=10 -rss_limit_mb=2048 -max_len=4096 -print_final_stats=1
                   ${CMAKE_BINARY_DIR}/fuzz-corpus/work ${_seeds})
  set_tests_properties(fuzz_request_decoding PROPERTIES FIXTURES_REQUIRED fuzz_seeds TIMEOUT 120)
  file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz-corpus/work)
else()
  message(STATUS "fuzz: clang++ with libFuzzer not found; fuzz_request_decoding will report itself skipped")
  add_test(NAME fuzz_request_decoding
           COMMAND sh -c "echo 'fuzz_request_decoding skipped: no clang++ with libFuzzer at configure time (apt install clang), or a sanitizer build'; exit 77")
  set_tests_properties(fuzz_request_decoding PROPERTIES SKIP_RETURN_CODE 77)
endif()
