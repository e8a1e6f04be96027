# voxcast: the one command-line tool (info, render, serve, replay, bench, keygen, phantom).
add_executable(voxcast main.cpp cmd_info.cpp cmd_phantom.cpp)
target_link_libraries(voxcast PRIVATE vx_common $<TARGET_NAME_IF_EXISTS:vx_kernels> CLI11::CLI11 vx_warnings)
set_target_properties(voxcast PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
