// The mask-set format: exact round trip, validation of every field and PNG, atomic replace.
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <filesystem>
#include <string>

#include <unistd.h>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/parallel.h"
#include "pugs/masks/mask_set.h"

namespace pugs::masks {
namespace {

class MaskSetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("pugs_mask_set_test_" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  static std::vector<MaskSet> Example() {
    std::vector<MaskSet> sets(2);
    sets[0].image = "view_00.png";
    sets[0].width = 40;
    sets[0].height = 30;
    cv::Mat1b a = cv::Mat1b::zeros(30, 40), b = cv::Mat1b::zeros(30, 40);
    cv::circle(a, {12, 10}, 6, 255, -1);
    cv::rectangle(b, cv::Rect(20, 5, 15, 22), 1, -1);  // 1 = inside too: MakeMask binarises
    b(3, 39) = 7;
    sets[0].masks.push_back(MakeMask(a, 0.93f, 0.971f, 1));
    sets[0].masks.push_back(MakeMask(b, 0.5f, 0.123456789f, 0));
    sets[1].image = "images/view_01.jpg";  // a view name with a folder: the stem names the set
    sets[1].width = 40;
    sets[1].height = 30;  // no masks in this one
    return sets;
  }
  static nlohmann::json Provenance() { return {{"provider", "classic"}, {"options", {{"scales", 3}}}}; }

  void Write() { WriteMaskSets(dir_ / "m", Example(), Provenance()); }
  std::filesystem::path dir_;
};

std::string ErrorOf(const std::filesystem::path& dir) {
  try {
    ReadMaskSets(dir);
  } catch (const DataError& e) {
    return e.what();
  }
  return "";
}

// fuzz_mask_index: a number too large for a double in masks.json escaped as nlohmann's
// out_of_range exception, whose message names no file
// (fuzz/regressions/mask_index_number_overflow is that masks.json).
TEST_F(MaskSetTest, NumberOverflowInTheIndexIsADataErrorNamingTheFile) {
  const auto regression = std::filesystem::path(PUGS_SOURCE_DIR) / "fuzz" / "regressions" / "mask_index_number_overflow";
  std::filesystem::create_directories(dir_ / "m");
  std::filesystem::copy_file(regression, dir_ / "m" / "masks.json");
  EXPECT_NE(ErrorOf(dir_ / "m").find("masks.json"), std::string::npos) << ErrorOf(dir_ / "m");
}

TEST_F(MaskSetTest, MakeMaskFillsAreaAndBox) {
  cv::Mat1b pixels = cv::Mat1b::zeros(10, 10);
  pixels(2, 3) = 1;
  pixels(7, 5) = 200;
  const Mask mask = MakeMask(pixels);
  EXPECT_EQ(mask.area, 2);
  EXPECT_EQ(mask.bbox, cv::Rect(3, 2, 3, 6));
  EXPECT_EQ(mask.pixels(2, 3), 255);
  EXPECT_EQ(mask.pixels(0, 0), 0);
  EXPECT_EQ(MaskSetDirName("a/b/view_01.png"), "view_01");
}

TEST_F(MaskSetTest, RoundTripIsExact) {
  Write();
  const auto expected = Example();
  const auto sets = ReadMaskSets(dir_ / "m");
  ASSERT_EQ(sets.size(), 2u);
  for (std::size_t i = 0; i < sets.size(); ++i) {
    EXPECT_EQ(sets[i].image, expected[i].image);
    EXPECT_EQ(sets[i].width, 40);
    EXPECT_EQ(sets[i].height, 30);
    ASSERT_EQ(sets[i].masks.size(), expected[i].masks.size());
    for (std::size_t m = 0; m < sets[i].masks.size(); ++m) {
      const Mask& got = sets[i].masks[m];
      const Mask& want = expected[i].masks[m];
      EXPECT_EQ(cv::countNonZero(got.pixels != want.pixels), 0);
      EXPECT_EQ(got.area, want.area);
      EXPECT_EQ(got.bbox, want.bbox);
      EXPECT_EQ(got.predicted_iou, want.predicted_iou);  // exact: floats survive JSON
      EXPECT_EQ(got.stability_score, want.stability_score);
      EXPECT_EQ(got.level, want.level);
    }
  }
  EXPECT_EQ(sets[0].masks[1].area, 15 * 22 + 1);
  const auto index = nlohmann::json::parse(ReadTextFile(dir_ / "m/masks.json"));
  EXPECT_EQ(index["format"], "pugs.masks/1");
  EXPECT_EQ(index["provider"], "classic");
  EXPECT_EQ(index["options"]["scales"], 3);
  EXPECT_EQ(index["images"][1]["dir"], "view_01");
  EXPECT_EQ(index["images"][0]["masks"], 2);
  const cv::Mat png = cv::imread((dir_ / "m/view_00/001.png").string(), cv::IMREAD_UNCHANGED);
  EXPECT_EQ(png.type(), CV_8UC1);
  EXPECT_EQ(cv::countNonZero(png == 255), 15 * 22 + 1);
  EXPECT_EQ(cv::countNonZero(png), 15 * 22 + 1);
  // Written with one bit per pixel (IHDR bit depth, byte 24; colour type 0 = grey, byte 25).
  const std::string bytes = ReadTextFile(dir_ / "m/view_00/001.png");
  ASSERT_GT(bytes.size(), 26u);
  EXPECT_EQ(bytes.substr(12, 4), "IHDR");
  EXPECT_EQ(int(bytes[24]), 1);
  EXPECT_EQ(int(bytes[25]), 0);
  // An 8-bit 0 / 255 PNG (earlier pugs, or a SAM script's cv2.imwrite) reads the same.
  cv::imwrite((dir_ / "m/view_00/001.png").string(), png);
  EXPECT_EQ(int(ReadTextFile(dir_ / "m/view_00/001.png")[24]), 8);
  const auto again = ReadMaskSets(dir_ / "m");
  EXPECT_EQ(cv::countNonZero(again[0].masks[1].pixels != sets[0].masks[1].pixels), 0);
  EXPECT_EQ(again[0].masks[1].area, sets[0].masks[1].area);
}

TEST_F(MaskSetTest, RewriteReplacesAndLeavesNothingElse) {
  Write();
  auto sets = Example();
  sets.pop_back();
  WriteMaskSets(dir_ / "m", sets, Provenance());
  EXPECT_EQ(ReadMaskSets(dir_ / "m").size(), 1u);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "m/view_01"));
  std::size_t entries = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir_)) entries += entry.path().filename() != "m";
  EXPECT_EQ(entries, 0u);  // no staging or old folder left behind
}

TEST_F(MaskSetTest, WriterRefusesInconsistentSetsAndForeignFolders) {
  auto sets = Example();
  sets[0].masks[0].area += 1;
  EXPECT_THROW(WriteMaskSets(dir_ / "a", sets, Provenance()), std::invalid_argument);
  sets = Example();
  sets[0].masks[0].pixels = cv::Mat1b::zeros(31, 40);
  EXPECT_THROW(WriteMaskSets(dir_ / "a", sets, Provenance()), std::invalid_argument);
  sets = Example();
  sets[1].image = "other/view_00.png";  // same stem
  EXPECT_THROW(WriteMaskSets(dir_ / "a", sets, Provenance()), std::invalid_argument);
  EXPECT_THROW(WriteMaskSets(dir_ / "a", Example(), nlohmann::json{{"provider", "x"}}), std::invalid_argument);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "a"));
  // A non-empty folder that is not a previous output is never replaced.
  std::filesystem::create_directories(dir_ / "home");
  WriteTextAtomically(dir_ / "home/precious.txt", "x");
  EXPECT_THROW(WriteMaskSets(dir_ / "home", Example(), Provenance()), DataError);
  EXPECT_TRUE(std::filesystem::exists(dir_ / "home/precious.txt"));
}

TEST_F(MaskSetTest, SetsAreWrittenAndReadOneAtATime) {
  // Made one at a time while the staging folder is written: the same folder as from the vector.
  const auto example = Example();
  std::vector<std::size_t> made;
  WriteMaskSets(
      dir_ / "s", example.size(),
      [&](std::size_t i) {
        made.push_back(i);
        return example[i];
      },
      Provenance());
  EXPECT_EQ(made, (std::vector<std::size_t>{0, 1}));
  Write();
  for (const char* file : {"masks.json", "view_00/index.json", "view_00/000.png", "view_00/001.png"})
    EXPECT_EQ(ReadTextFile(dir_ / "s" / file), ReadTextFile(dir_ / "m" / file)) << file;
  // Read one at a time, in masks.json's order.
  std::vector<std::string> images;
  std::vector<std::size_t> counts;
  ReadMaskSets(dir_ / "s",
               [&](MaskSet&& set) { images.push_back(set.image), counts.push_back(set.masks.size()); });
  EXPECT_EQ(images, (std::vector<std::string>{"view_00.png", "images/view_01.jpg"}));
  EXPECT_EQ(counts, (std::vector<std::size_t>{2, 0}));
  // A failing producer, or a bad set made late, leaves the previous folder as it was.
  const std::string before = ReadTextFile(dir_ / "s/masks.json");
  auto failing = [&](std::size_t i) {
    if (i == 1) throw DataError("the second image", "cannot be read");
    return example[i];
  };
  EXPECT_THROW(WriteMaskSets(dir_ / "s", 2, failing, Provenance()), DataError);
  auto same_stem = [&](std::size_t i) {
    MaskSet set = example[i];
    if (i == 1) set.image = "other/view_00.png";
    return set;
  };
  EXPECT_THROW(WriteMaskSets(dir_ / "s", 2, same_stem, Provenance()), std::invalid_argument);
  EXPECT_EQ(ReadTextFile(dir_ / "s/masks.json"), before);
  EXPECT_EQ(ReadMaskSets(dir_ / "s").size(), 2u);
  std::size_t entries = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir_))
    entries += entry.path().filename().string().size() > 1;
  EXPECT_EQ(entries, 0u);  // no staging folder left behind
}

TEST_F(MaskSetTest, ReaderNamesTheBadFile) {
  EXPECT_NE(ErrorOf(dir_ / "none").find("none"), std::string::npos);
  Write();
  const auto m = dir_ / "m";
  // A mask of the wrong size.
  cv::imwrite((m / "view_00/000.png").string(), cv::Mat1b::zeros(30, 41));
  EXPECT_NE(ErrorOf(m).find("000.png: is 41x30, the image is 40x30"), std::string::npos) << ErrorOf(m);
  Write();
  // Grey levels other than 0 / 255.
  cv::Mat1b grey = cv::imread((m / "view_00/000.png").string(), cv::IMREAD_UNCHANGED);
  grey.setTo(128, grey == 255);
  cv::imwrite((m / "view_00/000.png").string(), grey);
  EXPECT_NE(ErrorOf(m).find("values other than 0 and 255"), std::string::npos) << ErrorOf(m);
  Write();
  // An RGB mask.
  cv::imwrite((m / "view_00/001.png").string(), cv::Mat3b::zeros(30, 40));
  EXPECT_NE(ErrorOf(m).find("001.png: must be 8-bit single-channel"), std::string::npos) << ErrorOf(m);
  Write();
  // A pixel changed: area and PNG disagree.
  cv::Mat1b changed = cv::imread((m / "view_00/000.png").string(), cv::IMREAD_UNCHANGED);
  changed(0, 0) = 255;
  cv::imwrite((m / "view_00/000.png").string(), changed);
  EXPECT_NE(ErrorOf(m).find("index.json: masks[0]: area"), std::string::npos) << ErrorOf(m);
  Write();
  // A missing PNG, a missing index, bad JSON, a wrong format string, a count mismatch.
  std::filesystem::remove(m / "view_00/001.png");
  EXPECT_NE(ErrorOf(m).find("001.png: missing"), std::string::npos) << ErrorOf(m);
  Write();
  std::filesystem::remove(m / "view_01/index.json");
  EXPECT_NE(ErrorOf(m).find("view_01/index.json: missing"), std::string::npos) << ErrorOf(m);
  Write();
  WriteTextAtomically(m / "view_01/index.json", "{ nope");
  EXPECT_NE(ErrorOf(m).find("view_01/index.json: not valid JSON"), std::string::npos) << ErrorOf(m);
  Write();
  // A number beyond double's range (found by fuzz_mask_index): still an error naming the file.
  WriteTextAtomically(m / "view_01/index.json", "{\"width\": 1e999}");
  EXPECT_NE(ErrorOf(m).find("view_01/index.json: not valid JSON"), std::string::npos) << ErrorOf(m);
  Write();
  auto index = nlohmann::json::parse(ReadTextFile(m / "masks.json"));
  index["format"] = "pugs.masks/2";
  WriteTextAtomically(m / "masks.json", index.dump());
  EXPECT_NE(ErrorOf(m).find("masks.json: format is \"pugs.masks/2\""), std::string::npos) << ErrorOf(m);
  index["format"] = "pugs.masks/1";
  index["images"][0]["masks"] = 3;
  WriteTextAtomically(m / "masks.json", index.dump());
  EXPECT_NE(ErrorOf(m).find("holds 2 masks, masks.json says 3"), std::string::npos) << ErrorOf(m);
  index["images"][0]["masks"] = 2;
  index["images"][0]["dir"] = "../m";
  WriteTextAtomically(m / "masks.json", index.dump());
  EXPECT_NE(ErrorOf(m).find("plain folder name"), std::string::npos) << ErrorOf(m);
  index["images"] = nlohmann::json::array();
  WriteTextAtomically(m / "masks.json", index.dump());
  EXPECT_NE(ErrorOf(m).find("lists no images"), std::string::npos) << ErrorOf(m);
}

// The PNGs of a set are decoded in parallel; with several bad ones the error is still the first
// in index order, on any number of threads. The one-pass pixel check also finds a box that does
// not match and an empty mask's (0, 0, 0, 0) box.
TEST_F(MaskSetTest, ParallelReaderReportsTheFirstBadMaskInOrder) {
  std::vector<MaskSet> sets(1);
  sets[0].image = "many.png";
  sets[0].width = 64;
  sets[0].height = 48;
  for (int m = 0; m < 40; ++m) {
    cv::Mat1b pixels = cv::Mat1b::zeros(48, 64);
    if (m != 7) cv::rectangle(pixels, cv::Rect(m % 50, m % 30, 5 + m % 9, 4 + m % 7), 255, -1);  // 7: empty
    sets[0].masks.push_back(MakeMask(pixels));
  }
  const auto m = dir_ / "many";
  WriteMaskSets(m, sets, Provenance());
  std::vector<MaskSet> read = ReadMaskSets(m);
  ASSERT_EQ(read.size(), 1u);
  ASSERT_EQ(read[0].masks.size(), 40u);
  for (int i = 0; i < 40; ++i) {
    EXPECT_EQ(read[0].masks[i].bbox, sets[0].masks[i].bbox) << i;
    EXPECT_EQ(cv::countNonZero(read[0].masks[i].pixels != sets[0].masks[i].pixels), 0) << i;
  }
  EXPECT_EQ(read[0].masks[7].bbox, cv::Rect());
  // Masks 31, 12 and 25 broken in three ways: 12 is named, whatever the threads.
  cv::imwrite((m / "many/031.png").string(), cv::Mat3b::zeros(48, 64));
  std::filesystem::remove(m / "many/025.png");
  cv::Mat1b moved = cv::Mat1b::zeros(48, 64);
  moved(sets[0].masks[12].bbox + cv::Point(1, 0)).setTo(255);  // same area, box shifted
  cv::imwrite((m / "many/012.png").string(), moved);
  for (int threads : {1, 2, 4}) {
    ParallelArena arena(threads);
    const std::string error = arena.Execute([&] { return ErrorOf(m); });
    EXPECT_NE(error.find("masks[12]: bbox does not match the pixels of 012.png"), std::string::npos)
        << threads << ": " << error;
  }
}

TEST(MaskIntegers, InRangeNeverWraps) {
  using nlohmann::json;
  EXPECT_EQ(IntegerInRange(json(768), 0, 1000), 768);
  EXPECT_EQ(IntegerInRange(json(-3), -5, 5), -3);
  EXPECT_EQ(IntegerInRange(json(0), 0, 0), 0);
  EXPECT_FALSE(IntegerInRange(json(4294968064ULL), 0, 2147483647));  // 2^32 + 768: not 768
  EXPECT_FALSE(IntegerInRange(json(18446744073709551615ULL), 0, 9223372036854775807LL));
  EXPECT_FALSE(IntegerInRange(json(-1), 0, 10));
  EXPECT_FALSE(IntegerInRange(json(11), 0, 10));
  EXPECT_FALSE(IntegerInRange(json(5.0), 0, 10));  // a float is not an integer here
  EXPECT_FALSE(IntegerInRange(json("5"), 0, 10));
  EXPECT_FALSE(IntegerInRange(json(3), -10, -1));  // an unsigned value against a negative range
}

}  // namespace
}  // namespace pugs::masks
