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
