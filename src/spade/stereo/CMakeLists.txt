# Sparse depth from stereo and feature tracks (OpenCV SIFT); absent from LibTorch-only builds.
set(_stereo_excluded "")
if(NOT SPADE_HAVE_OPENCV_IMGCODECS)
  list(APPEND _stereo_excluded stereo_sparse_bench.cc)  # reads the Middlebury ground truth with OpenCV's codecs
endif()
spade_add_module(NAME stereo DEPS spade_geometry spade_io PRIVATE_DEPS ${OpenCV_LIBS} EXCLUDE ${_stereo_excluded})
