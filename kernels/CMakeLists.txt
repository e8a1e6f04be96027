# vx_kernels: the shared ray caster (header-only, include/vx/kernels) and the CPU backend.
add_library(vx_kernels STATIC
  cpu/cpu_renderer.cpp
  cpu/skip_pyramid.cpp
  cpu/thread_pool.cpp)
target_include_directories(vx_kernels PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(vx_kernels
  PUBLIC vx_common Threads::Threads
  PRIVATE vx_warnings)

# ---- CUDA backend (nvcc only; kernels/cuda) ----------------------------------------------------
# listGpuDevices() comes from the CUDA backend where it is built, else from the CPU-only stub.
if(VOXCAST_WITH_CUDA)
  add_subdirectory(cuda)
  target_link_libraries(vx_kernels PUBLIC vx_kernels_cuda)
else()
  target_sources(vx_kernels PRIVATE cpu/gpu_devices_none.cpp)
endif()
