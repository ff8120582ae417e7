# Sparse depth from stereo and feature tracks (OpenCV SIFT); absent from LibTorch-only builds.
spade_add_module(NAME stereo DEPS spade_geometry spade_io PRIVATE_DEPS ${OpenCV_LIBS})
