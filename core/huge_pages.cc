#include "core/huge_pages.h"

#include <sys/mman.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>

#ifdef __GLIBC__
#include <malloc.h>
#endif

extern char** environ;

namespace geoalign {

void AdviseHugePages(void* data, size_t bytes) {
#ifdef MADV_HUGEPAGE
  constexpr size_t kHuge = size_t{2} << 20;
  if (!data || bytes < 2 * kHuge) return;
  char* p = static_cast<char*>(data);
  const size_t skip = (kHuge - reinterpret_cast<uintptr_t>(p) % kHuge) % kHuge;
  const size_t len = (bytes - skip) / kHuge * kHuge;  // bytes >= 2 kHuge > skip
  if (len > 0) madvise(p + skip, len, MADV_HUGEPAGE);
#else
  (void)data;
  (void)bytes;
#endif
}

void KeepFreedMemory() {
#ifdef __GLIBC__
  for (char** e = environ; e && *e; ++e) {
    if (std::strncmp(*e, "MALLOC_", 7) == 0 || std::strncmp(*e, "GLIBC_TUNABLES=", 15) == 0) return;
  }
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  mallopt(M_TOP_PAD, 256 << 20);
#endif
}

}  // namespace geoalign
