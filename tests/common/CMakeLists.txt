vx_add_gtest(vx_common_tests
  SOURCES math_test.cpp volume_test.cpp real_data_test.cpp dicom_synthetic_test.cpp
          nrrd_nifti_test.cpp cli_test.cpp dicom_seg_test.cpp
  LIBS DCMTK::dcmdata vx_nifti)
add_dependencies(vx_common_tests voxcast)
