add_subdirectory(voxcast)
