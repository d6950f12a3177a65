#include <cstdio>
#include <exception>
#include <new>

#include "app/commands.h"
#include "core/cancel.h"
#include "core/error.h"

namespace geoalign {

int RunGuarded(SubcommandFn run, int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const Interrupted& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return InterruptExitCode();
  } catch (const Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return static_cast<int>(e.code());
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "error: out of memory\n");
    return static_cast<int>(ExitCode::kInternal);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: internal: %s\n", e.what());
    return static_cast<int>(ExitCode::kInternal);
  }
}

}  // namespace geoalign
