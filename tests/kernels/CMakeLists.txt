# Ray-caster tests: TF tables, camera and clipping, analytic images, float32 vs float64, skipping.
include(GoogleTest)

if(NOT DEFINED VOXCAST_SHARED_DIR)
  set(VOXCAST_SHARED_DIR ${CMAKE_SOURCE_DIR}/../shared)
endif()

add_executable(vx_kernels_test
  tf_test.cpp
  camera_clip_test.cpp
  render_analytic_test.cpp
  render_precision_test.cpp
  skip_test.cpp
  cpu_renderer_test.cpp
  convergence_test.cpp
  breadth_first_test.cpp
  gradient_volume_test.cpp
  transparent_values_test.cpp)
# gradient_volume.h is the CPU backend's own header (kernels/cpu).
target_include_directories(vx_kernels_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/kernels/cpu)
target_compile_definitions(vx_kernels_test PRIVATE VOXCAST_SHARED_DIR="${VOXCAST_SHARED_DIR}")
target_link_libraries(vx_kernels_test PRIVATE vx_kernels GTest::gtest_main vx_warnings)
set_target_properties(vx_kernels_test PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
gtest_discover_tests(vx_kernels_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 LABELS kernels)

# Segments: synthetic label volumes and the real abdomen CT with its label map (which needs the
# unpacked DICOM series: the test_data fixture of vx_add_gtest).
vx_add_gtest(vx_segments_test SOURCES segments_test.cpp LIBS vx_kernels)
target_include_directories(vx_segments_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(vx_segments_test PRIVATE VOXCAST_SHARED_DIR="${VOXCAST_SHARED_DIR}")

# One-click navigation: a synthetic box behind a slab, and organs of the real abdomen CT.
vx_add_gtest(vx_navigate_test SOURCES navigate_test.cpp LIBS vx_kernels)
target_include_directories(vx_navigate_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(vx_navigate_test PRIVATE VOXCAST_SHARED_DIR="${VOXCAST_SHARED_DIR}")
