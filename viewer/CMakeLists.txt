# voxcast-viewer (DESIGN.md §7): three layers, each its own library so the lower ones are tested
# without a display. Qt 5.15 and VTK 9.1 appear only here (and in the viewer's tests).
find_package(Qt5 5.15 REQUIRED COMPONENTS Core Widgets)
find_package(VTK 9.1 REQUIRED COMPONENTS GUISupportQt RenderingOpenGL2 RenderingAnnotation InteractionWidgets
                                         InteractionStyle RenderingFreeType FiltersSources CommonCore)

# state: plain data and the script language; no Qt, no VTK.
add_library(vx_viewer_state STATIC state/view_state.cpp state/script.cpp)
target_include_directories(vx_viewer_state PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(vx_viewer_state PUBLIC vx_common vx_net PRIVATE vx_warnings)

# logic: the RenderClient thread, the interactive/still policy, the local server; Qt Core only.
add_library(vx_viewer_logic STATIC logic/frame_policy.cpp logic/histogram.cpp logic/render_client.cpp logic/local_server.cpp)
set_target_properties(vx_viewer_logic PROPERTIES AUTOMOC ON)
target_link_libraries(vx_viewer_logic PUBLIC vx_viewer_state Qt5::Core Threads::Threads PRIVATE vx_warnings)

# widgets: Qt Widgets + VTK.
add_library(vx_viewer_widgets STATIC
  widgets/render_view.cpp widgets/tf_editor.cpp widgets/main_window.cpp widgets/script_runner.cpp
  widgets/segment_panel.cpp)
set_target_properties(vx_viewer_widgets PROPERTIES AUTOMOC ON)
target_link_libraries(vx_viewer_widgets PUBLIC vx_viewer_logic Qt5::Widgets ${VTK_LIBRARIES} PRIVATE vx_warnings)

add_executable(voxcast-viewer app/main.cpp)
target_link_libraries(voxcast-viewer PRIVATE vx_viewer_widgets CLI11::CLI11 vx_warnings)
set_target_properties(voxcast-viewer PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
vtk_module_autoinit(TARGETS vx_viewer_widgets voxcast-viewer MODULES ${VTK_LIBRARIES})
# --local starts the voxcast beside it: build it with the viewer.
add_dependencies(voxcast-viewer voxcast)
