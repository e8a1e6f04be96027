# vx_server: the render server (DESIGN.md §5); `voxcast serve` wraps it, tests/server drives it.
add_library(vx_server STATIC
  src/server.cpp
  src/catalog.cpp
  src/placement.cpp
  src/validate.cpp
  src/device_worker.cpp
  src/encoder.cpp
  src/command_log.cpp)
target_include_directories(vx_server PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                     PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src ${CPPZMQ_INCLUDE_DIR})
target_link_libraries(vx_server
  PUBLIC vx_common
  PRIVATE vx_backends vx_proto vx_net vx_warnings DCMTK::dcmdata PkgConfig::VX_ZMQ Threads::Threads)

# vx_server_latency: the end-to-end latency benchmark (a program, not a test; docs/SERVER.md).
add_executable(vx_server_latency bench/latency_bench.cpp)
target_link_libraries(vx_server_latency PRIVATE vx_server vx_net CLI11::CLI11 vx_warnings)
set_target_properties(vx_server_latency PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# vx_record_session: plays the TR's clinician workload against a voxcast serve --log-commands DIR,
# recording the sessions of data/sessions/ (docs/REPLAY.md).
add_executable(vx_record_session bench/record_session.cpp)
target_link_libraries(vx_record_session PRIVATE vx_net CLI11::CLI11 vx_warnings)
set_target_properties(vx_record_session PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# vx_command_log_bench: what --log-commands costs the frontend, bursts with and without the log.
add_executable(vx_command_log_bench bench/command_log_bench.cpp)
target_include_directories(vx_command_log_bench PRIVATE ${CPPZMQ_INCLUDE_DIR})
target_link_libraries(vx_command_log_bench PRIVATE vx_server vx_proto CLI11::CLI11 PkgConfig::VX_ZMQ vx_warnings)
set_target_properties(vx_command_log_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
