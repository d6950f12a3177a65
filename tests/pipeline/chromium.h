#pragma once
// Headless Chromium for the HTML tests: a page as a person sees it, after
// its scripts ran (report_html_test.cc, pipeline_test.cc).
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <string>

namespace geoalign {

// Debian's chromium, or "" when it is not installed.
inline std::string ChromiumPath() {
  for (const char* p : {"/usr/bin/chromium", "/usr/bin/chromium-browser"}) {
    if (std::filesystem::exists(p)) return p;
  }
  return "";
}

// The DOM after scripts ran, as Chromium serialises it.
inline std::string DumpDom(const std::filesystem::path& html) {
  // A profile per process: parallel test processes must not share one.
  const std::filesystem::path profile = std::filesystem::path(GEOALIGN_TEST_TMP_DIR) /
                                        ("chromium-profile-" + std::to_string(::getpid()));
  std::filesystem::create_directories(profile);
  const std::string cmd =
      ChromiumPath() +
      " --headless --no-sandbox --disable-gpu --disable-quic --no-first-run"
      " --disable-background-networking --disable-component-update --disable-sync"
      " --user-data-dir=" +
      profile.string() + " --virtual-time-budget=10000 --dump-dom 'file://" +
      std::filesystem::absolute(html).string() + "' 2>/dev/null";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  if (!p) return out;
  std::array<char, 65536> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  pclose(p);
  return out;
}

}  // namespace geoalign
