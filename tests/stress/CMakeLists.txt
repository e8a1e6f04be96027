# Numerical-stability stress suite (issue 4): the bounded CTest part (label "stress") and the long
# randomized run as its own program (vx_stress_random), whose summary goes into docs/ACCURACY.md.
include(GoogleTest)

add_executable(vx_stress_test
  stress_geometry_test.cpp
  stress_volume_tf_test.cpp
  stress_property_test.cpp)
target_include_directories(vx_stress_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests/kernels)
target_link_libraries(vx_stress_test PRIVATE vx_kernels GTest::gtest_main vx_warnings)
set_target_properties(vx_stress_test PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
gtest_discover_tests(vx_stress_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 LABELS stress)

# Not a CTest test: run by hand, e.g. `vx_stress_random --cases 2000 --seed 1`.
add_executable(vx_stress_random stress_random.cpp)
target_include_directories(vx_stress_random PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests/kernels)
# GTest::gtest only for the AssertionResult helpers of stress_util.h; it has its own main.
target_link_libraries(vx_stress_random PRIVATE vx_kernels GTest::gtest vx_warnings)
set_target_properties(vx_stress_random PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
# render_test_util.h (shared image metrics) names the shared data folder.
target_compile_definitions(vx_stress_test PRIVATE VOXCAST_SHARED_DIR="${VOXCAST_SHARED_DIR}")
target_compile_definitions(vx_stress_random PRIVATE VOXCAST_SHARED_DIR="${VOXCAST_SHARED_DIR}")
