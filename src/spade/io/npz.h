// NumPy .npz archives (numpy.savez / savez_compressed): a zip (zip_archive.h) of .npy entries (npy.h).
#pragma once

#include <string>

#include "spade/io/npy.h"

namespace spade {

// Reads one array of a .npz archive (entries stored or deflated; deflate needs a build with zlib).
// entry "" = the archive's only entry; "name" also finds "name.npy". Throws spade::Error naming the file when it
// is missing, not a zip, has no such entry (listing the entries), is compressed with another method, or the
// build lacks zlib.
NpyArray ReadNpzArray(const std::string& path, const std::string& entry = "");
// Whether ReadNpzArray can inflate deflated entries (built with zlib).
bool NpzDeflateSupported();

}  // namespace spade
