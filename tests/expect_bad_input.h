#pragma once
// One check for the bad-input convention (core/error.h): `f` throws an Error
// with exit code 3 whose message names `file` and says `fragment`.

#include <functional>
#include <string>

#include <gtest/gtest.h>

#include "core/error.h"

namespace geoalign::testing {

inline void ExpectBadInput(const std::function<void()>& f, const std::string& file,
                           const std::string& fragment) {
  try {
    f();
    FAIL() << "expected BadInput for " << file;
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

}  // namespace geoalign::testing
