# Benchmark programs that need a peer renderer (VTK): built with the tests, run by scripts/bench-cpu.sh.
if(NOT TARGET vx_vtk_reference_test)
  return()  # no VTK
endif()
add_executable(vx_cpu_peer_bench cpu_peer_bench.cpp ${CMAKE_CURRENT_SOURCE_DIR}/../render/vtk_reference.cpp)
target_link_libraries(vx_cpu_peer_bench PRIVATE vx_test_support vx_kernels ${VTK_LIBRARIES})
vtk_module_autoinit(TARGETS vx_cpu_peer_bench MODULES ${VTK_LIBRARIES})
set_target_properties(vx_cpu_peer_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
