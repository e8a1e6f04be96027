# vx_header_check: compiles every public header of common/ and kernels/include/ alone in a plain C++
# translation unit (STYLE.md G1), so each one includes what it uses and the shared host/device
# headers build without nvcc. Part of the normal build, so CI runs it.
function(vx_add_header_check)
  file(GLOB_RECURSE headers CONFIGURE_DEPENDS
       ${PROJECT_SOURCE_DIR}/common/include/vx/*.h
       ${PROJECT_SOURCE_DIR}/kernels/include/vx/*.h)
  set(sources)
  foreach(h IN LISTS headers)
    file(RELATIVE_PATH rel ${PROJECT_SOURCE_DIR} ${h})
    string(MAKE_C_IDENTIFIER ${rel} id)
    set(src ${CMAKE_BINARY_DIR}/header_check/${id}.cpp)
    file(CONFIGURE OUTPUT ${src} CONTENT "#include \"${h}\"\n")
    list(APPEND sources ${src})
  endforeach()
  add_library(vx_header_check OBJECT ${sources})
  target_include_directories(vx_header_check PRIVATE ${PROJECT_SOURCE_DIR}/common/include
                                                     ${PROJECT_SOURCE_DIR}/kernels/include)
  target_link_libraries(vx_header_check PRIVATE nlohmann_json::nlohmann_json vx_warnings)
endfunction()
