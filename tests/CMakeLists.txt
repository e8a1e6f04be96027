include(GoogleTest)

# Real CT data: unpacked from ${VOXCAST_SHARED_DIR}/data into the build tree by a CTest fixture, so
# a plain `ctest` works. Tests that need it skip with a message where shared/ is absent.
set(VX_TEST_DATA_DIR ${CMAKE_BINARY_DIR}/testdata)
add_test(NAME unpack_test_data
         COMMAND ${CMAKE_SOURCE_DIR}/scripts/unpack-test-data.sh ${VOXCAST_SHARED_DIR}/data ${VX_TEST_DATA_DIR})
set_tests_properties(unpack_test_data PROPERTIES FIXTURES_SETUP test_data)

add_library(vx_test_support INTERFACE)
target_include_directories(vx_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(vx_test_support INTERFACE
  VX_SHARED_DIR="${VOXCAST_SHARED_DIR}"
  VX_TEST_DATA_DIR="${VX_TEST_DATA_DIR}"
  VX_VOXCAST_BINARY="$<TARGET_FILE:voxcast>")
target_link_libraries(vx_test_support INTERFACE GTest::gtest GTest::gtest_main vx_common vx_warnings)

# vx_add_gtest(NAME SOURCES... [LIBS ...]): one GoogleTest executable, each test case its own CTest test.
function(vx_add_gtest name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE vx_test_support ${T_LIBS})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
                       PROPERTIES FIXTURES_REQUIRED test_data TIMEOUT 300)
endfunction()

# VTK, the reference renderer and benchmark peer (tests/render, tests/bench only).
find_package(VTK 9.1 COMPONENTS CommonCore CommonDataModel RenderingCore RenderingOpenGL2 RenderingVolume
                                RenderingVolumeOpenGL2 InteractionStyle)

add_subdirectory(common)
add_subdirectory(kernels)
add_subdirectory(gpu)
add_subdirectory(render)
add_subdirectory(bench)
add_subdirectory(stress)
add_subdirectory(server)
add_subdirectory(fuzz)
if(VOXCAST_WITH_VIEWER)
  add_subdirectory(viewer)
endif()
