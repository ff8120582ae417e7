# Sparse depth from stereo and feature tracks (OpenCV SIFT); absent from LibTorch-only builds.
# stereo_sparse_bench.cc reads the Middlebury ground truth with OpenCV's codecs.
if(SPADE_WITH_OPENCV_IMGCODECS)
  spade_add_module(NAME stereo DEPS spade_geometry spade_io PRIVATE_DEPS ${OpenCV_LIBS})
else()
  spade_add_module(NAME stereo DEPS spade_geometry spade_io PRIVATE_DEPS ${OpenCV_LIBS} EXCLUDE stereo_sparse_bench.cc)
endif()
