#include "core/huge_pages.h"

#include <sys/mman.h>

#include <cstdint>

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

}  // namespace geoalign
