# The viewer (issue 7). vx_viewer_tests: the state and logic layers with no display (a real server
# in process on loopback). vx_viewer_gui_tests: the real window under its own Xvfb, driven by
# --script and by QTest.
find_package(Qt5 5.15 REQUIRED COMPONENTS Core Widgets Test)
# The viewer's VTK modules (tests/CMakeLists.txt finds a smaller set for the reference renderer).
find_package(VTK 9.1 REQUIRED COMPONENTS GUISupportQt RenderingOpenGL2 RenderingAnnotation InteractionWidgets
                                         InteractionStyle RenderingFreeType FiltersSources CommonCore)

# Test names start with "viewer." so that `ctest -R viewer` selects this suite.
add_executable(vx_viewer_tests view_state_test.cpp segments_state_test.cpp render_client_test.cpp)
# vx_kernels: the server tests' helpers (server_test_util.h) build local CpuRenderer options.
target_link_libraries(vx_viewer_tests PRIVATE vx_test_support vx_viewer_logic vx_server vx_kernels Qt5::Core)
set_target_properties(vx_viewer_tests PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
gtest_discover_tests(vx_viewer_tests TEST_PREFIX "viewer." DISCOVERY_TIMEOUT 60
                     PROPERTIES FIXTURES_REQUIRED test_data TIMEOUT 300 LABELS viewer)

add_executable(vx_viewer_gui_tests viewer_gui_test.cpp)
target_link_libraries(vx_viewer_gui_tests PRIVATE vx_test_support vx_viewer_widgets vx_server vx_kernels Qt5::Test)
target_compile_definitions(vx_viewer_gui_tests PRIVATE
  VX_VIEWER_BINARY="$<TARGET_FILE:voxcast-viewer>"
  VX_TEST_OUTPUT_DIR="${CMAKE_BINARY_DIR}/test-output/viewer")
vtk_module_autoinit(TARGETS vx_viewer_gui_tests MODULES ${VTK_LIBRARIES})
add_dependencies(vx_viewer_gui_tests voxcast-viewer)
# Debian's VTK renders through X11/GLX only: each test process gets its own Xvfb.
set_target_properties(vx_viewer_gui_tests PROPERTIES
  RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests
  CROSSCOMPILING_EMULATOR ${PROJECT_SOURCE_DIR}/scripts/with-xvfb.sh)
gtest_discover_tests(vx_viewer_gui_tests TEST_PREFIX "viewer.gui." DISCOVERY_TIMEOUT 120
                     PROPERTIES FIXTURES_REQUIRED test_data TIMEOUT 600 LABELS "viewer;xvfb")
