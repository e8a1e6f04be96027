# vx_warnings: the warning policy every Voxcast target links (INTERFACE, pbrt-v4 style).
add_library(vx_warnings INTERFACE)
target_compile_options(vx_warnings INTERFACE
  $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion>
  $<$<COMPILE_LANGUAGE:CUDA>:-Xcompiler=-Wall,-Wextra,-Wshadow>)
if(VOXCAST_WARNINGS_AS_ERRORS)
  target_compile_options(vx_warnings INTERFACE $<$<COMPILE_LANGUAGE:CXX>:-Werror>
                                               $<$<COMPILE_LANGUAGE:CUDA>:-Xcompiler=-Werror --Werror=all-warnings>)
endif()
