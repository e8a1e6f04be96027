# vx_common: types, math, the volume model and its loaders; shared by every other part.
add_library(vx_common STATIC
  src/volume/volume.cpp
  src/volume/phantom.cpp
  src/volume/resample.cpp
  src/volume/segment_stats.cpp
  src/io/dicom_series.cpp
  src/io/dicom_seg.cpp
  src/io/nrrd_io.cpp
  src/io/nifti_io.cpp
  src/io/volume_io.cpp
  src/io/volume_info.cpp
  src/io/presets.cpp
  src/codec/png.cpp
  src/tf/transfer_function.cpp
  src/geometry/camera.cpp
  src/geometry/navigate.cpp
  src/core/thread_pool.cpp)
target_include_directories(vx_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(vx_common
  PUBLIC nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE vx_warnings DCMTK::dcmdata DCMTK::dcmimgle DCMTK::dcmjpeg DCMTK::dcmjpls DCMTK::dcmseg DCMTK::dcmfg
          DCMTK::dcmiod vx_nifti vx_teem PNG::PNG)
target_compile_definitions(vx_common PRIVATE
  VOXCAST_SOURCE_PRESETS_DIR="${PROJECT_SOURCE_DIR}/data/presets")

# The wire protocol (common/proto) and the client library with the image codecs (common/src/net).
add_subdirectory(proto)
add_subdirectory(src/net)
