# io's headers need only the core types: the codecs and parsers behind them link PRIVATE.
set(_io_private_deps nlohmann_json::nlohmann_json yaml-cpp)
if(SPADE_WITH_OPENCV)
  list(APPEND _io_private_deps ${OpenCV_LIBS})
  if(SPADE_HAVE_OPENEXR)
    list(APPEND _io_private_deps OpenEXR::OpenEXR)
  endif()
endif()
# The files that need OpenCV's image codecs (image and depth-image files, plots) and those that need OpenCV's
# core and imgproc (colour views, XML calibration); without them the rest of the module (npy, PFM, PGM/PPM, CSV,
# lists, PLY) still builds, and the *_noopencv.cc files stand in.
set(_io_codec_files image_io.cc image_io_test.cc depth_io_opencv.cc depth_io_test.cc flsea_test.cc line_plot.cc)
set(_io_opencv_files colorize.cc colorize_test.cc intrinsics_io_opencv.cc)
set(_io_excluded "")
if(NOT SPADE_HAVE_OPENCV)
  list(APPEND _io_excluded ${_io_opencv_files})
endif()
if(NOT SPADE_HAVE_OPENCV_IMGCODECS)
  list(APPEND _io_excluded ${_io_codec_files})
endif()
spade_add_module(NAME io DEPS spade_core PRIVATE_DEPS ${_io_private_deps} EXCLUDE ${_io_excluded})
# SPADE_HAVE_OPENCV / SPADE_HAVE_OPENEXR: the generated spade/config.h (top-level CMakeLists.txt).
# npz.cc (ReadNpzArray) inflates deflated .npz entries with zlib; without it, deflated entries throw.
find_package(ZLIB QUIET)
if(ZLIB_FOUND)
  target_link_libraries(spade_io PRIVATE ZLIB::ZLIB)
  set_source_files_properties(npz.cc PROPERTIES COMPILE_DEFINITIONS SPADE_HAVE_ZLIB=1)
endif()
