#pragma once
// The one validation convention of every stage's options (design.md):
// `bool IsValid(std::string* error) const`, checked where the options enter
// the library; invalid options are a usage error (exit 2).

#include <string>

#include "core/error.h"

namespace geoalign {

// Throws UsageError("WHAT: why") when `options.IsValid` says no.
template <typename Options>
void ThrowIfInvalid(const Options& options, const char* what) {
  std::string error;
  if (!options.IsValid(&error)) throw UsageError(std::string(what) + ": " + error);
}

}  // namespace geoalign
