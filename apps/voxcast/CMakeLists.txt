# voxcast: the one command-line tool (info, render, serve, replay, bench, keygen, phantom).
add_executable(voxcast main.cpp options.cpp cmd_info.cpp cmd_phantom.cpp cmd_render.cpp cmd_bench.cpp cmd_convert.cpp cmd_seg_export.cpp cmd_serve.cpp cmd_replay.cpp cmd_keygen.cpp)
target_link_libraries(voxcast PRIVATE vx_common vx_backends vx_server vx_net CLI11::CLI11 vx_warnings)
set_target_properties(voxcast PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
# The TR's stand-in presets live beside the checkout (../shared/presets); bench finds them by name.
target_compile_definitions(voxcast PRIVATE VOXCAST_SHARED_PRESETS_DIR="${VOXCAST_SHARED_DIR}/presets"
  VOXCAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
