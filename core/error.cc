#include "core/error.h"

namespace geoalign {

int ExitCodeSeverity(ExitCode code) {
  switch (code) {
    case ExitCode::kOk:
      return 0;
    case ExitCode::kNoAnswer:
      return 1;
    case ExitCode::kUsage:
      return 2;
    case ExitCode::kBadInput:
      return 3;
    case ExitCode::kInternal:
      return 4;
    case ExitCode::kInterrupted:
    case ExitCode::kTerminated:
      return 5;
  }
  return 4;
}

ExitCode MoreSevere(ExitCode a, ExitCode b) {
  return ExitCodeSeverity(a) >= ExitCodeSeverity(b) ? a : b;
}

}  // namespace geoalign
