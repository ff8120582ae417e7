// Process heap policy for real-time inference loops.
#pragma once

namespace spade {

// Keeps memory that is freed inside the process for reuse instead of handing it back to the kernel.
//
// glibc serves every allocation above 32 MiB with its own mmap() and returns it with munmap() on free, so each
// frame's large activation tensors (a 64-channel 336x448 float32 map is 38 MB) arrive as fresh pages that the
// kernel must fault in and zero, every frame. With this policy (glibc: mallopt M_MMAP_MAX = 0, M_TRIM_THRESHOLD
// = max) the second frame onwards reuses the first frame's pages. Measured with `spade bench --hashinit ... --runs 3
// --no-stereo` at 336x448, 2 threads: fp32 network 2014 -> 688 ms (refinement 1608 -> 356 ms), bf16 about
// 700 -> 447 ms. The cost: the process keeps its peak heap size (it does not shrink after a large frame).
//
// Process-wide and irreversible; affects allocations made afterwards. Returns false where it is not available
// (not glibc, or a sanitizer runtime that replaces malloc) and then changes nothing.
bool RetainFreedMemory();

}  // namespace spade
