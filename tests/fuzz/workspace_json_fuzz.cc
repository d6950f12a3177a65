// libFuzzer target: the readers of the workspace's JSON files other than
// nadir.json: level.json (reconstruct/workspace), REG.json and georef.json
// (georef/georef), the GPS prior of reconstruct.json (reconstruct/gps_prior).
// The first byte picks the reader, the rest is the file. Every input ends in
// a result or an Error (exit 3 naming the file), never a crash or undefined
// behaviour. Built and run by scripts/fuzz.sh.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>

#include "core/error.h"
#include "georef/georef.h"
#include "reconstruct/gps_prior.h"
#include "reconstruct/workspace.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const std::string path =
      "/tmp/geoalign_ws_json_fuzz_" + std::to_string(getpid()) + ".json";
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return 0;
  std::fwrite(data + 1, 1, size - 1, f);
  std::fclose(f);
  try {
    switch (data[0] % 4) {
      case 0:
        (void)geoalign::ReadLevelJson(path);
        break;
      case 1:
        (void)geoalign::ReadRegistrationJson(path);
        break;
      case 2:
        (void)geoalign::ReadGeorefJson(path);
        break;
      default:
        (void)geoalign::ReadGpsPriorJson(path);
        break;
    }
  } catch (const geoalign::Error&) {
  }
  return 0;
}
