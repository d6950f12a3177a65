#include <atomic>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/file_util.h"
#include "core/json_io.h"
#include "core/log.h"
#include "core/parallel.h"
#include "core/progress.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

fs::path TestDir(const std::string& name) {
  const fs::path d = fs::path(GEOALIGN_TEST_TMP_DIR) / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

TEST(ParallelFor, VisitsEveryIndexOnce) {
  std::vector<std::atomic<int>> hits(1000);
  ParallelFor(
      0, 1000, [&](int64_t i, int) { hits[i]++; }, 4, 7);
  for (auto& h : hits) EXPECT_EQ(h.load(), 1);
}

TEST(ParallelFor, RethrowsTaskException) {
  EXPECT_THROW(ParallelFor(
                   0, 100,
                   [](int64_t i, int) {
                     if (i == 42) throw std::runtime_error("boom");
                   },
                   2),
               std::runtime_error);
}

TEST(ThreadPool, FutureRethrows) {
  ThreadPool pool(2);
  auto ok = pool.Submit([] {});
  auto bad = pool.Submit([] { throw std::logic_error("bad"); });
  EXPECT_NO_THROW(ok.get());
  EXPECT_THROW(bad.get(), std::logic_error);
}

TEST(Json, MatrixRoundTripAsListOfRows) {
  Eigen::MatrixXd m(2, 3);
  m << 1, 2, 3, 4, 5, 6;
  const Json j = JsonFromMatrix(m);
  EXPECT_EQ(j.dump(), "[[1.0,2.0,3.0],[4.0,5.0,6.0]]");
  EXPECT_EQ(MatrixFromJson(j, 2, 3, "m"), m);
  EXPECT_THROW(MatrixFromJson(j, 3, 2, "m"), std::invalid_argument);
}

TEST(Json, FilesWrittenAtomicallyAndBadFilesNamed) {
  const fs::path d = TestDir("json");
  Json j;
  j["a"] = 1;
  WriteJsonFileAtomic(d / "x.json", j);
  EXPECT_EQ(ReadJsonFile(d / "x.json")["a"], 1);
  // No temporary left behind.
  int files = 0;
  for (auto& e : fs::directory_iterator(d)) files += e.is_regular_file();
  EXPECT_EQ(files, 1);

  std::ofstream(d / "broken.json") << "{ not json";
  try {
    ReadJsonFile(d / "broken.json");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("broken.json"), std::string::npos);
  }
  try {
    ReadJsonFile(d / "missing.json");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
  }
}

TEST(AtomicOutput, UncommittedTemporaryIsRemoved) {
  const fs::path d = TestDir("atomic");
  fs::path temp;
  {
    AtomicOutput out(d / "image.png");
    temp = out.temp_path();
    EXPECT_EQ(temp.extension(), ".png");
    std::ofstream(temp) << "partial";
  }
  EXPECT_FALSE(fs::exists(temp));
  EXPECT_FALSE(fs::exists(d / "image.png"));
}

TEST(AtomicOutput, UnwritableFolderIsBadInput) {
  try {
    WriteFileAtomic("/proc/geoalign-cannot-write-here/x.txt", "x");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
  }
}

TEST(Progress, JsonLineFields) {
  EXPECT_EQ(ProgressEventToJsonLine({"match", 3, 10, "pairs"}),
            R"({"stage":"match","done":3,"total":10,"message":"pairs"})");
}

TEST(Progress, BarShowsEta) {
  // Half done after 10 s: 10 s to go.
  EXPECT_EQ(FormatProgressBar({"extract", 5, 10, ""}, 10.0, 10),
            "extract [#####.....] 5/10  ETA 0:10");
  EXPECT_EQ(FormatProgressBar({"extract", 10, 10, "done"}, 75.0, 4),
            "extract [####] 10/10  1:15  done");
}

TEST(Log, SinkAndLevel) {
  std::vector<std::string> got;
  SetLogSink([&](LogLevel, const std::string& m) { got.push_back(m); });
  SetLogLevel(LogLevel::kWarning);
  LogInfo("hidden");
  LogWarning("shown");
  SetLogSink(nullptr);
  SetLogLevel(LogLevel::kInfo);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0], "shown");
}

TEST(ExitCodes, SeverityOrder) {
  EXPECT_EQ(MoreSevere(ExitCode::kNoAnswer, ExitCode::kBadInput), ExitCode::kBadInput);
  EXPECT_EQ(MoreSevere(ExitCode::kOk, ExitCode::kNoAnswer), ExitCode::kNoAnswer);
  EXPECT_EQ(MoreSevere(ExitCode::kInternal, ExitCode::kBadInput), ExitCode::kInternal);
}

}  // namespace
}  // namespace geoalign
