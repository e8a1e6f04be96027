# vx_kernels: the shared ray caster (header-only, include/vx/kernels) and the CPU backend.
add_library(vx_kernels STATIC
  cpu/cpu_renderer.cpp
  cpu/skip_pyramid.cpp
  cpu/segments.cpp
  cpu/gradient_volume.cpp)
target_include_directories(vx_kernels PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(vx_kernels
  PUBLIC vx_common Threads::Threads
  PRIVATE vx_warnings)

# ---- CUDA backend (nvcc only; kernels/cuda) ----------------------------------------------------
# vx_backends: what executables link, the CPU backend plus the CUDA one where it is built; without
# CUDA, listGpuDevices() reports none and CudaRenderer's constructor says why.
add_library(vx_backends INTERFACE)
if(VOXCAST_WITH_CUDA)
  add_subdirectory(cuda)
  target_link_libraries(vx_backends INTERFACE vx_kernels vx_kernels_cuda)
else()
  add_library(vx_kernels_nocuda STATIC cpu/gpu_devices_none.cpp cpu/cuda_renderer_none.cpp)
  target_link_libraries(vx_kernels_nocuda PUBLIC vx_kernels PRIVATE vx_warnings)
  target_link_libraries(vx_backends INTERFACE vx_kernels vx_kernels_nocuda)
endif()
