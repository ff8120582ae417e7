#include "spade/util/memory.h"

#include <climits>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace spade {

bool RetainFreedMemory() {
#if defined(__GLIBC__)
  // mallopt returns 1 on success; both settings are needed: no mmap'd chunks, and no trimming of the heap top.
  const int no_mmap = mallopt(M_MMAP_MAX, 0);
  const int no_trim = mallopt(M_TRIM_THRESHOLD, INT_MAX);
  return no_mmap == 1 && no_trim == 1;
#else
  return false;
#endif
}

}  // namespace spade
