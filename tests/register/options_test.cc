#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "core/error.h"
#include "register/gate.h"
#include "register/memory_raster.h"
#include "register/options_json.h"
#include "register/register.h"

namespace geoalign {
namespace {

TEST(RegisterOptions, EveryStageIsValidByDefault) {
  std::string e;
  EXPECT_TRUE(FeatureOptions().IsValid(&e)) << e;
  EXPECT_TRUE(MatchOptions().IsValid(&e)) << e;
  EXPECT_TRUE(DenseSearchOptions().IsValid(&e)) << e;
  EXPECT_TRUE(FieldAlignOptions().IsValid(&e)) << e;
  EXPECT_TRUE(RegisterOptions().IsValid(&e)) << e;
  EXPECT_TRUE(RegistrationHints().IsValid(&e)) << e;
}

TEST(RegisterOptions, InvalidNestedOptionsAreNamed) {
  RegisterOptions o;
  std::string e;
  o.field_align.max_iterations = 0;
  EXPECT_FALSE(o.IsValid(&e));
  EXPECT_NE(e.find("max_iterations"), std::string::npos) << e;
  o = RegisterOptions();
  o.vote_cell_px = 0;
  EXPECT_FALSE(o.IsValid(&e));
  EXPECT_NE(e.find("vote_cell_px"), std::string::npos) << e;
  o = RegisterOptions();
  o.verify_tile_px = 100;
  EXPECT_FALSE(o.IsValid(&e));
  EXPECT_NE(e.find("verify_tile_px"), std::string::npos) << e;
}

TEST(RegisterOptions, JsonHoldsEveryEffectiveOption) {
  RegisterOptions o;
  o.rotation_steps = 7;
  o.features.type = FeatureType::kOrb;
  o.dense.candidates = 5;
  const Json j = RegisterOptionsToJson(o);
  EXPECT_EQ(j.at("rotation_steps"), 7);
  EXPECT_EQ(j.at("features").at("type"), "orb");
  EXPECT_EQ(j.at("dense").at("candidates"), 5);
  EXPECT_EQ(j.at("field_align").at("max_samples"), 5000);
  EXPECT_EQ(j.at("matching").at("ratio"), 0.85);
  EXPECT_EQ(j.at("seed"), 42);
  EXPECT_GE(j.size(), 60u);  // the top level, plus the nested stages
}

TEST(Register, InvalidOptionsOrHintsAreUsageErrorsNamingTheOption) {
  const MemoryRaster raster(ProceduralTexture(200, 200, 3));
  const ImageU8 query(64, 64, 3, 128);
  RegisterOptions o;
  o.rotation_steps = 0;
  try {
    Register(query, ImageU8(), raster, RegistrationHints(), o);
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kUsage);
    EXPECT_NE(std::string(e.what()).find("rotation_steps"), std::string::npos) << e.what();
  }
  RegistrationHints h;
  h.scale_tolerance = 2;
  try {
    Register(query, ImageU8(), raster, h, RegisterOptions());
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kUsage);
    EXPECT_NE(std::string(e.what()).find("scale_tolerance"), std::string::npos) << e.what();
  }
}

TEST(ConfidenceGate, JudgesItsInputsNotTheReport) {
  RegisterOptions o;
  GateInputs in;
  in.num_inliers = 200;
  in.inlier_ratio = 0.9;
  in.coverage = 0.9;
  in.residual_level_px = 0.1;
  in.dense_score = 0.9;
  in.scale = 1.0;
  in.log10_nfa = -20;
  RegistrationReport r;
  r.residual_px = 100;  // not judged: the inputs' level residual is
  r.confidence_terms["residual_level_px"] = 100;
  ApplyConfidenceGate(o, {}, in, &r);
  EXPECT_EQ(r.status, "ok");
  EXPECT_EQ(r.confidence_terms["residual_level_px"], 0.1);
}

}  // namespace
}  // namespace geoalign
