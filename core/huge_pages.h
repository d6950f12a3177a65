#pragma once
// Large buffers backed by transparent huge pages where the kernel offers them
// on request (/sys/kernel/mm/transparent_hugepage/enabled = madvise, as on
// Debian): a buffer of hundreds of megabytes otherwise takes one page fault
// per 4 KB on its first touch, which on a virtual machine costs more than
// filling it (measured: a 1M-splat PLY read 2.6 s with 4 KB pages, 0.7 s with
// 2 MB ones). Advice only: where it is refused nothing changes.

#include <cstddef>
#include <vector>

namespace geoalign {

// madvise(MADV_HUGEPAGE) of the 2 MB-aligned part of [data, data + bytes);
// nothing under 4 MB. Never fails.
void AdviseHugePages(void* data, size_t bytes);

// glibc's allocator told to keep what the process frees: no trimming of the
// heap and blocks under 32 MB from the heap rather than fresh mmaps, so a
// buffer freed and allocated again (OpenCV's SIFT pyramids, per octave and
// per image) is not faulted in again page by page (measured: `register`
// 1.70 -> 0.91 s wall, docs/benchmarks.md). The peak memory is unchanged;
// it is just not given back before the process ends. Nothing is changed when
// the user set any MALLOC_*_ tunable, or outside glibc.
void KeepFreedMemory();

// The same settings as glibc tunables, with malloc's own heap and mmaps on
// transparent huge pages (glibc.malloc.hugetlb=1). Tunables are read when a
// process starts, so `geoalign` sets them for the program it execs (measured
// on the 2-core VM: `register` of a 1024 px query with the index warm, median
// 1.82 -> 1.41 s wall, user 2.2 -> 1.4 s, the peak memory +1%; `render` of
// 200k splats 0.267 -> 0.230 s, of 1M 1.415 -> 1.353 s; docs/benchmarks.md).
inline constexpr const char* kMallocTunables =
    "glibc.malloc.hugetlb=1:glibc.malloc.mmap_threshold=33554432:"
    "glibc.malloc.trim_threshold=1073741824:glibc.malloc.top_pad=268435456";
// Set beside GLIBC_TUNABLES when it holds kMallocTunables because geoalign
// put it there (not the user).
inline constexpr const char* kMallocTunablesMarker = "GEOALIGN_MALLOC_TUNABLES";

// True when the user set any MALLOC_*_ variable or GLIBC_TUNABLES of their own.
bool UserSetMallocTunables();

// execv(path, argv) with GLIBC_TUNABLES = kMallocTunables (and the marker)
// in the environment, unless the user set tunables of their own (then a
// plain execv). Returns only when execv failed (errno says why).
void ExecWithMallocTunables(const char* path, char** argv);

// For a program's main: this program run again with the tunables (execv of
// /proc/self/exe), once, unless the user set their own; where that is not
// possible, KeepFreedMemory.
void RestartWithMallocTunables(char** argv);

// The environment for another program (COLMAP, Slurm's commands): this
// process's, without the tunables ExecWithMallocTunables set (a user's own
// are passed on). Points into `environ`: valid until it changes.
std::vector<char*> EnvironmentWithoutOurTunables();

// v->resize(n) with the new storage advised before it is first touched.
template <typename T>
void ResizeOnHugePages(std::vector<T>* v, size_t n) {
  if (n > v->capacity()) {
    v->reserve(n);
    AdviseHugePages(v->data(), n * sizeof(T));
  }
  v->resize(n);
}

}  // namespace geoalign
