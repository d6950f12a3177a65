// Sizes declared by outside bytes checked before anything is allocated for
// them (PLY counts, image headers), the workspace lock between two processes,
// and the cancellation flag (issue 17).
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "core/cancel.h"
#include "core/error.h"
#include "core/image_header.h"
#include "core/json_io.h"
#include "core/parallel.h"
#include "core/ply_io.h"
#include "core/timer.h"
#include "core/workspace_lock.h"
#include "tests/expect_bad_input.h"
#include "tests/stale_lock.h"
#include "tests/tiff_bytes.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;
using geoalign::testing::ExpectBadInput;

fs::path TestDir(const std::string& name) {
  const fs::path d = fs::path(GEOALIGN_TEST_TMP_DIR) / ("reliability_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

void WriteBytes(const fs::path& p, const std::string& s) {
  std::ofstream out(p, std::ios::binary);
  out << s;
}

// A binary PLY whose header declares `declared` vertices but holds `held` (15 KB for 1280).
fs::path PlyDeclaring(const fs::path& dir, const std::string& declared, int held) {
  const fs::path p = dir / ("declares_" + declared + ".ply");
  std::string s = "ply\nformat binary_little_endian 1.0\nelement vertex " + declared +
                  "\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  s.append(static_cast<size_t>(held) * 12, '\0');
  WriteBytes(p, s);
  return p;
}

TEST(PlySizes, MoreVerticesThanTheFileHoldsIsBadInputNamingTheFile) {
  const fs::path dir = TestDir("ply");
  for (const char* declared : {"100000000000", "9000000000000000000", "1281"}) {
    const fs::path p = PlyDeclaring(dir, declared, 1280);
    ExpectBadInput([&] { ReadPointsPly(p.string()); }, p.string(), "more than the file's");
    ExpectBadInput([&] { ReadSplatsPly(p.string()); }, p.string(), "more than the file's");
    ExpectBadInput([&] { ReadMeshPly(p.string()); }, p.string(), "more than the file's");
  }
  // The exact count reads.
  const PointCloud cloud = ReadPointsPly(PlyDeclaring(dir, "1280", 1280).string());
  EXPECT_EQ(cloud.positions.size(), 1280u);
}

TEST(PlySizes, AsciiCountsAreCheckedToo) {
  const fs::path dir = TestDir("ply_ascii");
  const fs::path p = dir / "ascii.ply";
  WriteBytes(p,
             "ply\nformat ascii 1.0\nelement vertex 100000000000\nproperty float x\n"
             "property float y\nproperty float z\nend_header\n0 0 0\n1 1 1\n");
  ExpectBadInput([&] { ReadPointsPly(p.string()); }, p.string(), "more than the file's");
}

std::string PngHeader(uint32_t w, uint32_t h) {
  std::string s = "\x89PNG\r\n\x1a\n";
  s += std::string("\0\0\0\x0dIHDR", 8);
  for (uint32_t v : {w, h}) {
    for (int k = 3; k >= 0; --k) s.push_back(static_cast<char>((v >> (8 * k)) & 0xFF));
  }
  s += std::string("\x08\x02\0\0\0", 5);  // 8-bit RGB
  s += std::string(4, '\0');              // CRC (not checked here)
  return s;
}

std::string JpegHeader(uint16_t w, uint16_t h) {
  std::string s = "\xFF\xD8";
  s += std::string("\xFF\xE0\x00\x10JFIF\0\x01\x01\0\0\x01\0\x01\0\0", 18);  // APP0
  s += std::string("\xFF\xC0\x00\x11\x08", 5);                               // SOF0, 8 bit
  s.push_back(static_cast<char>(h >> 8));
  s.push_back(static_cast<char>(h & 0xFF));
  s.push_back(static_cast<char>(w >> 8));
  s.push_back(static_cast<char>(w & 0xFF));
  s += std::string("\x03\x01\x22\0\x02\x11\x01\x03\x11\x01", 10);
  return s;
}

TEST(ImageHeaderSize, PngAndJpegDeclaredSizesAreRead) {
  const fs::path dir = TestDir("image");
  WriteBytes(dir / "a.png", PngHeader(30000, 20000));
  WriteBytes(dir / "b.jpg", JpegHeader(4000, 3000));
  WriteBytes(dir / "c.txt", "not an image");
  const auto png = ReadImageHeaderSize((dir / "a.png").string());
  ASSERT_TRUE(png.has_value());
  EXPECT_EQ(png->width, 30000);
  EXPECT_EQ(png->height, 20000);
  const auto jpg = ReadImageHeaderSize((dir / "b.jpg").string());
  ASSERT_TRUE(jpg.has_value());
  EXPECT_EQ(jpg->width, 4000);
  EXPECT_EQ(jpg->height, 3000);
  EXPECT_FALSE(ReadImageHeaderSize((dir / "c.txt").string()).has_value());
}

TEST(ImageHeaderSize, AnImageOverTheDecodeBudgetIsRefusedNamingTheFile) {
  const fs::path dir = TestDir("budget");
  const fs::path big = dir / "big.png";
  WriteBytes(big, PngHeader(30000, 30000));
  ExpectBadInput([&] { RequireDecodableSize(big.string()); }, big.string(), "30000 x 30000");
  const fs::path wide = dir / "zero.jpg";
  WriteBytes(wide, JpegHeader(0, 10));
  ExpectBadInput([&] { RequireDecodableSize(wide.string()); }, wide.string(), "0 x 10");
  const fs::path ok = dir / "photo.jpg";
  WriteBytes(ok, JpegHeader(8000, 6000));
  EXPECT_NO_THROW(RequireDecodableSize(ok.string()));
}

TEST(ImageHeaderSize, TiffDeclaredSizesAndTilesAreRead) {
  const fs::path dir = TestDir("tiff");
  struct Case {
    const char* name;
    bool little, big;
    uint32_t tile;
  };
  for (const Case& c : {Case{"le.tif", true, false, 0}, Case{"be.tif", false, false, 0},
                        Case{"bigtiff.tif", true, true, 0}, Case{"tiled.tif", false, false, 256}}) {
    WriteBytes(dir / c.name, testing::TiffBytes(c.little, 7000, 5000, c.tile, c.big));
    const auto size = ReadImageHeaderSize((dir / c.name).string());
    ASSERT_TRUE(size.has_value()) << c.name;
    EXPECT_EQ(size->width, 7000) << c.name;
    EXPECT_EQ(size->height, 5000) << c.name;
    EXPECT_EQ(size->block_width, c.tile > 0 ? 256 : 7000) << c.name;
    EXPECT_EQ(size->block_height, c.tile > 0 ? 256 : 5000) << c.name;
  }
}

TEST(ImageHeaderSize, OnlyPngJpegAndTiffWithReadableHeadersReachTheDecoder) {
  const fs::path dir = TestDir("formats");
  // OpenCV's other decoders pick their format from the bytes whatever the
  // name: a 20-byte PGM declaring 30000 x 30000 would allocate 2.7 GB.
  const fs::path pgm = dir / "photo.jpg";
  WriteBytes(pgm, "P5\n30000 30000\n255\n");
  ExpectBadInput([&] { RequireDecodableSize(pgm.string()); }, pgm.string(),
                 "not a PNG, JPEG or TIFF image");
  // Found by scripts/fuzz.sh (image): not OpenCV's JPEG signature (FF D8 FF),
  // so OpenCV's decoders went on to GDAL's, which claims "DTED" at byte 140.
  const fs::path dted = dir / "dted.jpg";
  WriteBytes(dted, std::string("\xFF\xD8\x00", 3) + std::string(137, '\0') + "DTED" +
                       std::string(20, '\0'));
  ExpectBadInput([&] { RequireDecodableSize(dted.string()); }, dted.string(), "not a PNG");
  const fs::path text = dir / "c.png";
  WriteBytes(text, "not an image");
  ExpectBadInput([&] { RequireDecodableSize(text.string()); }, text.string(), "not a PNG");
  // A known signature whose header ends before the size.
  const fs::path cut = dir / "cut.png";
  WriteBytes(cut, PngHeader(100, 100).substr(0, 20));
  ExpectBadInput([&] { RequireDecodableSize(cut.string()); }, cut.string(),
                 "the PNG header cannot be read");
  const fs::path no_frame = dir / "no_frame.jpg";
  WriteBytes(no_frame, std::string("\xFF\xD8\xFF\xDA\x00\x02", 6));
  ExpectBadInput([&] { RequireDecodableSize(no_frame.string()); }, no_frame.string(),
                 "the JPEG header cannot be read");
  // Bytes between segments are skipped as libjpeg skips them: the frame after
  // them still counts.
  const fs::path junk = dir / "junk.jpg";
  std::string j = JpegHeader(60000, 60000);
  j.insert(20, "junk");  // after SOI and APP0, before the frame header
  WriteBytes(junk, j);
  ExpectBadInput([&] { RequireDecodableSize(junk.string()); }, junk.string(), "60000 x 60000");
  // TIFF: the image, and a tile far larger than it (the decoder's buffer).
  const fs::path big = dir / "big.tif";
  WriteBytes(big, testing::TiffBytes(false, 30000, 30000));
  ExpectBadInput([&] { RequireDecodableSize(big.string()); }, big.string(), "30000 x 30000");
  const fs::path tiles = dir / "tiles.tif";
  WriteBytes(tiles, testing::TiffBytes(true, 8, 6, 16384));
  ExpectBadInput([&] { RequireDecodableSize(tiles.string()); }, tiles.string(),
                 "16384 x 16384-pixel tiles for a 8 x 6 image");
  const fs::path ok = dir / "ok.tif";
  WriteBytes(ok, testing::TiffBytes(true, 100, 100, 256));
  EXPECT_NO_THROW(RequireDecodableSize(ok.string()));
  // Missing or empty: left to the decoder, which names the file too.
  WriteBytes(dir / "empty.png", "");
  EXPECT_NO_THROW(RequireDecodableSize((dir / "empty.png").string()));
  EXPECT_NO_THROW(RequireDecodableSize((dir / "missing.png").string()));
}

TEST(JsonFiles, ANumberTooLargeForADoubleIsBadInputNamingTheFile) {
  // Found by scripts/fuzz.sh (nadir_json): nlohmann's out_of_range escaped as exit 1.
  const fs::path p = TestDir("json") / "nadir.json";
  WriteBytes(p, "{\"center\": [-0.5865986983e5103, 0], \"gsd\": 1}");
  ExpectBadInput([&] { ReadJsonFile(p); }, p.string(), "not valid JSON");
}

TEST(WorkspaceLock, ASecondProcessIsRefusedNamingTheHolder) {
  const fs::path ws = TestDir("lock");
  int ready[2], release[2];
  ASSERT_EQ(pipe(ready), 0);
  ASSERT_EQ(pipe(release), 0);
  const pid_t child = fork();
  if (child == 0) {
    {
      const WorkspaceLock lock(ws, "holder");
      char c = 1;
      if (write(ready[1], &c, 1) != 1) _exit(2);
      if (read(release[0], &c, 1) != 1) _exit(2);
    }  // released as a finishing command releases it
    _exit(0);
  }
  char c = 0;
  ASSERT_EQ(read(ready[0], &c, 1), 1);
  ExpectBadInput([&] { WorkspaceLock second(ws, "run"); }, ws.string(),
                 "in use by another geoalign (pid " + std::to_string(child));
  ASSERT_EQ(write(release[1], &c, 1), 1);
  int status = 0;
  waitpid(child, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  // Released cleanly: the next writer takes it without a takeover.
  const WorkspaceLock next(ws, "run");
  EXPECT_TRUE(next.took_over().empty()) << next.took_over();
}

TEST(WorkspaceLock, AStaleLockOfADeadProcessIsTakenOver) {
  const fs::path ws = TestDir("stale");
  const pid_t child = geoalign::testing::LeaveStaleLock(ws, "doomed");
  ASSERT_GT(child, 0) << "the lock holder did not die by SIGKILL";
  ASSERT_TRUE(fs::exists(WorkspaceLock::LockPath(ws)));
  const WorkspaceLock lock(ws, "run");
  EXPECT_NE(lock.took_over().find("pid " + std::to_string(child)), std::string::npos)
      << lock.took_over();
  EXPECT_NE(lock.took_over().find("command doomed"), std::string::npos) << lock.took_over();
}

TEST(Cancel, TheFlagThrowsAtTheNextSafePointWithTheSignalsExitCode) {
  ClearInterruptForTesting();
  EXPECT_NO_THROW(ThrowIfInterrupted("a loop"));
  RequestInterruptForTesting(SIGTERM);
  try {
    ThrowIfInterrupted("between tiles");
    ADD_FAILURE() << "no Interrupted";
  } catch (const Interrupted& e) {
    EXPECT_EQ(e.signal(), SIGTERM);
    EXPECT_NE(std::string(e.what()).find("SIGTERM (between tiles)"), std::string::npos);
  }
  EXPECT_EQ(InterruptExitCode(), 143);
  RequestInterruptForTesting(SIGINT);
  EXPECT_EQ(InterruptExitCode(), 130);
  ClearInterruptForTesting();
  EXPECT_FALSE(InterruptRequested());
}

TEST(Cancel, AParallelLoopStopsAtTheNextChunkAfterTheFlag) {
  ClearInterruptForTesting();
  std::atomic<int64_t> calls{0};
  try {
    ParallelFor(
        0, 1000000,
        [&](int64_t i, int) {
          ++calls;
          if (i == 5000) RequestInterruptForTesting(SIGINT);
        },
        2, 100);
    ADD_FAILURE() << "no Interrupted";
  } catch (const Interrupted& e) {
    EXPECT_EQ(e.signal(), SIGINT);
  }
  // The chunks under way finish; none is started after the flag.
  EXPECT_LT(calls.load(), 5000 + 4 * 100);
  ClearInterruptForTesting();
  calls = 0;
  ParallelFor(
      0, 1000, [&](int64_t, int) { ++calls; }, 2, 10);
  EXPECT_EQ(calls.load(), 1000);
}

// A binary PLY is read in blocks of about 8 MB: the flag is looked at before
// each, so a read that was asked to stop does not go through the file.
TEST(Cancel, APlyReadLooksAtTheFlagBetweenBlocks) {
  const fs::path d = TestDir("ply_blocks");
  PointCloud c;
  c.positions.assign(1200000, Eigen::Vector3d(1, 2, 3));  // 14 MB: two blocks
  WritePointsPly((d / "p.ply").string(), c);
  ClearInterruptForTesting();
  EXPECT_EQ(ReadPointsPly((d / "p.ply").string()).size(), c.size());
  RequestInterruptForTesting(SIGINT);
  try {
    ReadPointsPly((d / "p.ply").string());
    ADD_FAILURE() << "read through the flag";
  } catch (const Interrupted& e) {
    EXPECT_NE(std::string(e.what()).find("reading " + (d / "p.ply").string()), std::string::npos)
        << e.what();
  }
  ClearInterruptForTesting();
}

// SIGINT (through the handler the CLI installs) during a long ASCII read:
// the reader stops within 65536 rows, not at the end of the file.
TEST(Cancel, SigintDuringALongPlyReadStopsItPromptly) {
  const fs::path d = TestDir("ply_sigint");
  PointCloud c;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1000, 1000);
  for (int i = 0; i < 600000; ++i) c.positions.emplace_back(u(rng), u(rng), u(rng));
  PlyWriteOptions ascii;
  ascii.binary = false;
  const std::string path = (d / "ascii.ply").string();
  WritePointsPly(path, c, {}, ascii);
  ClearInterruptForTesting();
  Stopwatch full;
  ASSERT_EQ(ReadPointsPly(path).size(), c.size());
  const double full_s = full.Seconds();
  ASSERT_GT(full_s, 0.05) << "too quick a read to interrupt";
  InstallInterruptHandlers();
  Stopwatch watch;
  std::thread sender([&] {
    std::this_thread::sleep_for(std::chrono::duration<double>(full_s / 4));
    kill(getpid(), SIGINT);
  });
  bool interrupted = false;
  try {
    ReadPointsPly(path);
  } catch (const Interrupted&) {
    interrupted = true;
  }
  const double stopped_s = watch.Seconds();
  sender.join();
  std::signal(SIGINT, SIG_DFL);
  ClearInterruptForTesting();
  EXPECT_TRUE(interrupted) << "the read ended without stopping";
  std::printf("ASCII PLY of %zu points: read in %.2f s, stopped %.3f s after SIGINT\n", c.size(),
              full_s, stopped_s - full_s / 4);
  EXPECT_LT(stopped_s, full_s / 4 + full_s / 4) << "the read went on after SIGINT";
}

}  // namespace
}  // namespace geoalign
