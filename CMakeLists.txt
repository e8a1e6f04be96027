cmake_minimum_required(VERSION 3.25)

# CMake otherwise quietly builds sm_75 with nvcc 13 (DESIGN.md §9): pick Hopper before project().
if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
  set(CMAKE_CUDA_ARCHITECTURES 90 CACHE STRING "CUDA architectures to build for")
endif()

project(Voxcast VERSION 0.1.0 LANGUAGES C CXX)  # C: VTK's config asks for MPI's C component

include(CheckLanguage)
check_language(CUDA)
set(_vx_cuda_default OFF)
if(CMAKE_CUDA_COMPILER)
  set(_vx_cuda_default ON)
endif()

option(VOXCAST_WITH_CUDA "Build the CUDA backend (needs nvcc; runs only where a GPU is present)" ${_vx_cuda_default})
option(VOXCAST_WITH_VIEWER "Build voxcast-viewer (needs Qt 5.15 and VTK 9.1)" ON)
option(VOXCAST_BUILD_TESTS "Build the GoogleTest suite" ON)
option(VOXCAST_WARNINGS_AS_ERRORS "Treat compiler warnings as errors" OFF)
set(VOXCAST_SHARED_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../shared" CACHE PATH
    "The shared/ folder with real CT test data (optional; tests that need it skip without it)")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

if(VOXCAST_WITH_CUDA)
  enable_language(CUDA)
  # CMake 3.25 does not know nvcc's C++20 flag (CUDA_STANDARD 20 fails); nvcc 13 accepts it.
  set(CMAKE_CUDA20_STANDARD_COMPILE_OPTION "-std=c++20")
  set(CMAKE_CUDA20_EXTENSION_COMPILE_OPTION "-std=c++20")
  set(CMAKE_CUDA_STANDARD 20)
  set(CMAKE_CUDA_STANDARD_REQUIRED ON)
  find_package(CUDAToolkit REQUIRED)
endif()

include(cmake/VoxcastWarnings.cmake)
include(cmake/VoxcastHeaderCheck.cmake)

find_package(Threads REQUIRED)
find_package(DCMTK REQUIRED CONFIG)
find_package(ZLIB REQUIRED)
find_package(PNG REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_path(TEEM_INCLUDE_DIR teem/nrrd.h REQUIRED)
find_library(TEEM_LIBRARY teem REQUIRED)
# Debian 12's NIFTIConfig.cmake points at /usr/lib/libznz.so.3.0.0, which the package installs
# elsewhere; find nifticlib by hand instead.
find_path(NIFTI_INCLUDE_DIR nifti2_io.h PATH_SUFFIXES nifti REQUIRED)
find_library(NIFTI2_LIBRARY nifti2 REQUIRED)
find_library(ZNZ_LIBRARY znz REQUIRED)
add_library(vx_nifti INTERFACE)
target_include_directories(vx_nifti SYSTEM INTERFACE ${NIFTI_INCLUDE_DIR})
target_link_libraries(vx_nifti INTERFACE ${NIFTI2_LIBRARY} ${ZNZ_LIBRARY} ZLIB::ZLIB m)
add_library(vx_teem INTERFACE)
target_include_directories(vx_teem SYSTEM INTERFACE ${TEEM_INCLUDE_DIR})
target_link_libraries(vx_teem INTERFACE ${TEEM_LIBRARY})

add_subdirectory(common)
add_subdirectory(kernels)
add_subdirectory(server)
add_subdirectory(apps)
if(VOXCAST_WITH_VIEWER)
  add_subdirectory(viewer)
endif()
vx_add_header_check()

if(VOXCAST_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()

message(STATUS "Voxcast: CUDA backend ${VOXCAST_WITH_CUDA} (architectures ${CMAKE_CUDA_ARCHITECTURES}), "
               "tests ${VOXCAST_BUILD_TESTS}, shared data ${VOXCAST_SHARED_DIR}")
