# VTK's ray casters as the reference renderer. Debian's VTK renders through X11/GLX only, so every
# test of this executable runs under its own Xvfb (scripts/with-xvfb.sh).
if(NOT VTK_FOUND)  # found in tests/CMakeLists.txt
  message(STATUS "VTK not found: the VTK reference tests are not built")
  return()
endif()
add_executable(vx_vtk_reference_test vtk_reference.cpp vtk_reference_test.cpp)
target_link_libraries(vx_vtk_reference_test PRIVATE vx_test_support vx_kernels ${VTK_LIBRARIES})
target_compile_definitions(vx_vtk_reference_test PRIVATE VX_TEST_OUTPUT_DIR="${CMAKE_BINARY_DIR}/test-output")
vtk_module_autoinit(TARGETS vx_vtk_reference_test MODULES ${VTK_LIBRARIES})
set_target_properties(vx_vtk_reference_test PROPERTIES
  RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests
  CROSSCOMPILING_EMULATOR ${PROJECT_SOURCE_DIR}/scripts/with-xvfb.sh)
gtest_discover_tests(vx_vtk_reference_test DISCOVERY_TIMEOUT 120
                     PROPERTIES FIXTURES_REQUIRED test_data TIMEOUT 900 LABELS vtk)
