#include "core/huge_pages.h"

#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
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

namespace {

bool StartsWith(const char* s, const char* prefix) {
  return std::strncmp(s, prefix, std::strlen(prefix)) == 0;
}

bool OurTunablesSet() { return std::getenv(kMallocTunablesMarker) != nullptr; }

}  // namespace

bool UserSetMallocTunables() {
  for (char** e = environ; e && *e; ++e) {
    if (StartsWith(*e, "MALLOC_")) return true;
    if (StartsWith(*e, "GLIBC_TUNABLES=") && !OurTunablesSet()) return true;
  }
  return false;
}

void ExecWithMallocTunables(const char* path, char** argv) {
#ifdef __GLIBC__
  if (!UserSetMallocTunables()) {
    ::setenv("GLIBC_TUNABLES", kMallocTunables, 1);
    ::setenv(kMallocTunablesMarker, "1", 1);
    ::execv(path, argv);
    const int saved = errno;  // the environment as it was
    ::unsetenv("GLIBC_TUNABLES");
    ::unsetenv(kMallocTunablesMarker);
    errno = saved;
    return;
  }
#endif
  ::execv(path, argv);
}

void RestartWithMallocTunables(char** argv) {
  if (!OurTunablesSet() && !UserSetMallocTunables()) {
    char self[4096];  // as CurrentExecutablePath (core/subprocess, which uses this file)
    const ssize_t n = ::readlink("/proc/self/exe", self, sizeof(self) - 1);
    if (n > 0) {
      self[n] = 0;
      ExecWithMallocTunables(self, argv);
    }
  }
  KeepFreedMemory();  // the exec failed, or the tunables are in effect already
}

std::vector<char*> EnvironmentWithoutOurTunables() {
  const bool ours = OurTunablesSet();
  std::vector<char*> env;
  for (char** e = environ; e && *e; ++e) {
    if (ours &&
        (StartsWith(*e, "GLIBC_TUNABLES=") || (StartsWith(*e, kMallocTunablesMarker) &&
                                               (*e)[std::strlen(kMallocTunablesMarker)] == '='))) {
      continue;
    }
    env.push_back(*e);
  }
  env.push_back(nullptr);
  return env;
}

void KeepFreedMemory() {
#ifdef __GLIBC__
  // The user's tunables win; ours (GLIBC_TUNABLES set by the exec) are in effect.
  if (UserSetMallocTunables() || std::getenv("GLIBC_TUNABLES")) return;
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  mallopt(M_TOP_PAD, 256 << 20);
#endif
}

}  // namespace geoalign
