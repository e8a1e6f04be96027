# The render server over real sockets on loopback (issue 6): integration and bad-input tests, and
# unit tests of the protocol, validation, placement and codecs.
vx_add_gtest(vx_server_tests
  SOURCES server_test.cpp bad_input_test.cpp protocol_test.cpp cli_server_test.cpp gpu_server_test.cpp replay_test.cpp
          volume_info_test.cpp segments_server_test.cpp navigate_server_test.cpp jpeg_strips_test.cpp
  LIBS vx_server vx_net vx_proto vx_backends DCMTK::dcmdata PkgConfig::VX_ZMQ)
target_include_directories(vx_server_tests PRIVATE ${PROJECT_SOURCE_DIR}/server/src ${CPPZMQ_INCLUDE_DIR})
