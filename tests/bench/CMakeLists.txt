# The card's fetch rates (issue 5's limit: samples × fetches per sample against the measured
# trilinear rate). CUDA only, no VTK: before the VTK check below. Compiles without a GPU; run on
# the lent one: `bin/vx_gpu_texture_rate --json texture_rate.json`.
if(VOXCAST_WITH_CUDA)
  add_executable(vx_gpu_texture_rate gpu_texture_rate.cu)
  target_link_libraries(vx_gpu_texture_rate PRIVATE CUDA::cudart_static vx_warnings)
  set_target_properties(vx_gpu_texture_rate PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endif()

# How a lone frame's work falls on the CUDA kernels' warps, computed on the host (issue 5;
# BENCHMARKS.md, ninth session): `bin/vx_lane_work TORSO presets/bones.json ...`.
add_executable(vx_lane_work lane_work.cpp)
target_link_libraries(vx_lane_work PRIVATE vx_kernels vx_warnings)
set_target_properties(vx_lane_work PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# Benchmark programs that need a peer renderer (VTK): built with the tests, run by scripts/bench-cpu.sh.
if(NOT TARGET vx_vtk_reference_test)
  return()  # no VTK
endif()
add_executable(vx_cpu_peer_bench cpu_peer_bench.cpp ${CMAKE_CURRENT_SOURCE_DIR}/../render/vtk_reference.cpp)
target_link_libraries(vx_cpu_peer_bench PRIVATE vx_test_support vx_kernels ${VTK_LIBRARIES})
vtk_module_autoinit(TARGETS vx_cpu_peer_bench MODULES ${VTK_LIBRARIES})
set_target_properties(vx_cpu_peer_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
