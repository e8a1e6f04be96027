# vx_net: the client side of the protocol and the image codecs (host only; DESIGN.md §2: used by the
# viewer and the CLI, and the codecs by the server's encoder pool).
add_library(vx_net STATIC client.cpp image_codec.cpp curve.cpp command_log.cpp replay.cpp)
target_link_libraries(vx_net
  PUBLIC vx_common vx_proto
  PRIVATE vx_warnings PkgConfig::VX_ZMQ PkgConfig::VX_TURBOJPEG PkgConfig::VX_ZSTD PNG::PNG)
target_include_directories(vx_net PRIVATE ${CPPZMQ_INCLUDE_DIR})
