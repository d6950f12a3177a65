// The allocator keeps what the process frees (core/huge_pages.h): a 20 MB
// buffer freed stays in the heap for the next one, instead of going back to
// the kernel and being faulted in again page by page.
#include "core/huge_pages.h"

#include <cstdlib>
#include <cstring>

#include <gtest/gtest.h>

#ifdef __GLIBC__
#include <malloc.h>
#endif

namespace geoalign {
namespace {

#if defined(__SANITIZE_ADDRESS__)
#define GEOALIGN_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define GEOALIGN_ASAN 1
#endif
#endif

TEST(KeepFreedMemory, AFreedBufferStaysInTheHeap) {
#ifdef GEOALIGN_ASAN
  GTEST_SKIP() << "AddressSanitizer's allocator is not glibc's";
#elif defined(__GLIBC__)
  if (std::getenv("MALLOC_TRIM_THRESHOLD_") || std::getenv("GLIBC_TUNABLES")) {
    GTEST_SKIP() << "the user's MALLOC_ tunables win";
  }
  KeepFreedMemory();
  constexpr size_t kBytes = size_t{20} << 20;
  const size_t mapped_before = mallinfo2().hblkhd;
  char* p = static_cast<char*>(std::malloc(kBytes));
  ASSERT_NE(p, nullptr);
  std::memset(p, 1, kBytes);
  // Under 32 MB: from the heap, not a fresh mmap.
  EXPECT_LT(mallinfo2().hblkhd, mapped_before + kBytes);
  std::free(p);
  // Freed, and kept: the heap's free bytes hold it (no trim).
  EXPECT_GE(mallinfo2().fordblks, kBytes);
#else
  GTEST_SKIP() << "not glibc";
#endif
}

}  // namespace
}  // namespace geoalign
