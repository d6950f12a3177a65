// The satellite index kept on disk (register/satellite_index.h
// IndexCacheOptions): a warm index gives the cold answer, a corrupt entry is
// rebuilt, a changed raster file is another key.
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "register/image_util.h"
#include "register/memory_raster.h"
#include "register/register.h"
#include "tests/register/test_support.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

fs::path TestDir(const std::string& name) {
  const fs::path d = fs::path(GEOALIGN_TEST_TMP_DIR) / ("index_cache_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

struct CacheCase {
  cv::Mat sat, query, mask;
  Sim2 truth;
  fs::path raster_file;
};

// A 900 x 900 procedural raster written to a file (the cache's identity) and
// a 300 px query cut from it at 0.8 satellite px per query px, 35 degrees.
CacheCase MakeCase(const fs::path& dir, uint64_t seed) {
  CacheCase s;
  s.sat = ProceduralTexture(900, 900, seed);
  s.raster_file = dir / "sat.png";
  cv::imwrite(s.raster_file.string(), s.sat);
  s.truth = Truth(0.8, 35.0, Eigen::Vector2d(430, 470), 300, 300);
  CutQuery(s.sat, s.truth, 300, 300, &s.query, &s.mask);
  return s;
}

RegisterOptions FastOptions() {
  RegisterOptions o;
  o.dense_search = false;  // the features' path (the dense stage costs seconds)
  return o;
}

RegistrationReport RegisterWith(const CacheCase& s, const fs::path& cache_dir,
                                IndexCacheReport* cache_report) {
  MemoryRaster raster(s.sat);
  const RegisterOptions o = FastOptions();
  SatelliteIndex index(raster, o, {cache_dir.string(), s.raster_file.string()});
  const RegistrationReport r =
      Register(ImageU8FromMat(s.query), ImageU8FromMat(s.mask), raster, {}, o, nullptr, &index);
  *cache_report = index.cache_report();
  return r;
}

TEST(IndexCache, AWarmIndexGivesTheColdAnswer) {
  const fs::path d = TestDir("warm");
  const CacheCase s = MakeCase(d, 11);
  IndexCacheReport cold_cache, warm_cache;
  const RegistrationReport cold = RegisterWith(s, d / "cache", &cold_cache);
  ASSERT_TRUE(cold.ok()) << cold.reason;
  EXPECT_LT(MaxCornerError(cold.satellite_from_query, s.truth, 300, 300), 3.0);
  ASSERT_TRUE(cold_cache.enabled) << cold_cache.reason;
  EXPECT_EQ(cold_cache.hits, 0);
  EXPECT_GT(cold_cache.built, 0);
  EXPECT_GT(cold_cache.bytes_written, 0);
  EXPECT_GT(cold_cache.build_s, 0);

  const RegistrationReport warm = RegisterWith(s, d / "cache", &warm_cache);
  EXPECT_EQ(warm_cache.hits, cold_cache.built);
  EXPECT_EQ(warm_cache.built, 0);
  EXPECT_EQ(warm_cache.dir, cold_cache.dir);
  ASSERT_TRUE(warm.ok()) << warm.reason;
  EXPECT_EQ(warm.satellite_from_query.ToMatrix2x3(), cold.satellite_from_query.ToMatrix2x3());
  EXPECT_EQ(warm.num_inliers, cold.num_inliers);
  EXPECT_EQ(warm.confidence, cold.confidence);
}

TEST(IndexCache, ACorruptEntryIsRebuiltNotTrusted) {
  const fs::path d = TestDir("corrupt");
  const CacheCase s = MakeCase(d, 12);
  IndexCacheReport first, second, third;
  const RegistrationReport cold = RegisterWith(s, d / "cache", &first);
  ASSERT_TRUE(first.enabled) << first.reason;
  // Every entry damaged: one flipped byte in the middle, one cut short.
  int damaged = 0;
  for (const auto& e : fs::directory_iterator(first.dir)) {
    if (e.path().extension() != ".bin") continue;
    std::string bytes;
    {
      std::ifstream in(e.path(), std::ios::binary);
      bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    }
    if (damaged % 2 == 0)
      bytes[bytes.size() / 2] = static_cast<char>(bytes[bytes.size() / 2] ^ 0x5a);
    else
      bytes.resize(bytes.size() - 3);
    std::ofstream(e.path(), std::ios::binary | std::ios::trunc) << bytes;
    ++damaged;
  }
  ASSERT_GT(damaged, 0);
  const RegistrationReport again = RegisterWith(s, d / "cache", &second);
  EXPECT_EQ(second.hits, 0);
  EXPECT_EQ(second.rebuilt, damaged);
  EXPECT_EQ(second.built, first.built);
  ASSERT_FALSE(second.problems.empty());
  ASSERT_TRUE(again.ok()) << again.reason;
  EXPECT_EQ(again.satellite_from_query.ToMatrix2x3(), cold.satellite_from_query.ToMatrix2x3());
  // The rebuilt entries verify again.
  RegisterWith(s, d / "cache", &third);
  EXPECT_EQ(third.hits, first.built);
  EXPECT_EQ(third.rebuilt, 0);
}

TEST(IndexCache, AChangedRasterIsAnotherKey) {
  const fs::path d = TestDir("changed");
  CacheCase s = MakeCase(d, 13);
  IndexCacheReport first, second;
  RegisterWith(s, d / "cache", &first);
  // The same path, other content (another texture): not the old entries.
  s.sat = ProceduralTexture(900, 900, 99);
  cv::imwrite(s.raster_file.string(), s.sat);
  CutQuery(s.sat, s.truth, 300, 300, &s.query, &s.mask);
  const RegistrationReport r = RegisterWith(s, d / "cache", &second);
  EXPECT_NE(second.key, first.key);
  EXPECT_EQ(second.hits, 0);
  EXPECT_GT(second.built, 0);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_LT(MaxCornerError(r.satellite_from_query, s.truth, 300, 300), 3.0);
  // Other options that shape the index (the feature budget): another key too.
  RegisterOptions o = FastOptions();
  o.features.keypoints_per_megapixel /= 2;
  MemoryRaster raster(s.sat);
  SatelliteIndex index(raster, o, {(d / "cache").string(), s.raster_file.string()});
  EXPECT_NE(index.cache_report().key, second.key);
}

TEST(IndexCache, AnUnwritableFolderLeavesTheIndexInMemory) {
  const fs::path d = TestDir("unwritable");
  const CacheCase s = MakeCase(d, 14);
  std::ofstream(d / "file") << "x";  // a file where the folder would go
  IndexCacheReport cache;
  const RegistrationReport r = RegisterWith(s, d / "file" / "cache", &cache);
  EXPECT_FALSE(cache.enabled);
  EXPECT_FALSE(cache.reason.empty());
  ASSERT_TRUE(r.ok()) << r.reason;
}

}  // namespace
}  // namespace geoalign
