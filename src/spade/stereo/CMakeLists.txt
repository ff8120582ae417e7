# Sparse depth from stereo and feature tracks (OpenCV SIFT); absent from LibTorch-only builds.
spade_add_module(NAME stereo DEPS spade_geometry spade_checkpoint ${OpenCV_LIBS})
# The Motorcycle test inflates skimage's .npz (a deflated zip) with zlib; without zlib it skips.
find_package(ZLIB QUIET)
if(ZLIB_FOUND AND TARGET stereo_stereo_sparse_test)
  target_link_libraries(stereo_stereo_sparse_test PRIVATE ZLIB::ZLIB)
  target_compile_definitions(stereo_stereo_sparse_test PRIVATE SPADE_HAVE_ZLIB=1)
endif()
# middlebury.cc (ReadNpzArray) inflates deflated .npz entries with zlib; without it, deflated entries throw.
if(ZLIB_FOUND)
  target_link_libraries(spade_stereo PRIVATE ZLIB::ZLIB)
  target_compile_definitions(spade_stereo PRIVATE SPADE_HAVE_ZLIB=1)
endif()
