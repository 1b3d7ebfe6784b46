// Import of SAM automatic-generator outputs (amg.py PNG folders and COCO RLE JSON): exact masks,
// the RLE codecs against hand-worked pycocotools strings, and refusals that name the file.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <filesystem>
#include <fstream>
#include <random>

#include <unistd.h>

#include "pugs/core/error.h"
#include "pugs/masks/sam_import.h"

namespace pugs::masks {
namespace {

TEST(Rle, CompressedStringsMatchHandWorkedPycocotoolsEncoding) {
  // Small counts are one character each ('0' + c); from the fourth count on the difference to
  // the count two places before is coded; 20 needs a continuation character; -15 is one
  // sign-extended character.
  EXPECT_EQ(EncodeRleString({2, 3, 4}), "234");
  EXPECT_EQ(EncodeRleString({1, 2, 3, 4, 5}), "12322");
  EXPECT_EQ(EncodeRleString({10, 20, 3, 5}), ":d03A");
  EXPECT_EQ(DecodeRleString(":d03A"), (std::vector<std::uint32_t>{10, 20, 3, 5}));
  EXPECT_EQ(DecodeRleString("12322"), (std::vector<std::uint32_t>{1, 2, 3, 4, 5}));
  EXPECT_THROW(DecodeRleString("d"), std::invalid_argument);   // ends inside a number
  EXPECT_THROW(DecodeRleString("1 2"), std::invalid_argument);  // character outside the alphabet
}

TEST(Rle, RoundTripsRandomMasksColumnMajor) {
  std::mt19937 random(3);
  for (int trial = 0; trial < 20; ++trial) {
    cv::Mat1b mask(7 + trial, 11 + 2 * trial);
    for (auto& v : mask) v = (random() % 3 == 0) ? 255 : 0;
    const Rle rle = EncodeRle(mask);
    EXPECT_EQ(cv::countNonZero(DecodeRle(rle) != mask), 0);
    Rle again = rle;
    again.counts = DecodeRleString(EncodeRleString(rle.counts));
    EXPECT_EQ(again.counts, rle.counts);
  }
  // Column-major: a 2x3 mask with only pixel (row 1, col 0) inside is runs 1, 1, 4.
  cv::Mat1b one = cv::Mat1b::zeros(2, 3);
  one(1, 0) = 255;
  EXPECT_EQ(EncodeRle(one).counts, (std::vector<std::uint32_t>{1, 1, 4}));
  EXPECT_THROW(DecodeRle({2, 3, {1, 1}}), std::invalid_argument);  // runs do not cover the image
}

class SamImport : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = std::filesystem::temp_directory_path() / ("pugs_sam_import_" + std::to_string(::getpid()));
    std::filesystem::remove_all(root_);
    std::filesystem::create_directories(root_);
    a_ = cv::Mat1b::zeros(30, 40);
    b_ = cv::Mat1b::zeros(30, 40);
    cv::circle(a_, {10, 12}, 5, 255, -1);
    cv::rectangle(b_, cv::Rect(20, 3, 17, 9), 255, -1);
  }
  void TearDown() override { std::filesystem::remove_all(root_); }

  // SAM's bbox: x0, y0, x1 - x0, y1 - y0 with inclusive x1, y1.
  static std::string SamBox(const cv::Mat1b& m) {
    const cv::Rect r = cv::boundingRect(m);
    return std::to_string(r.x) + "," + std::to_string(r.y) + "," + std::to_string(r.width - 1) + "," +
           std::to_string(r.height - 1);
  }
  // As amg.py write_masks_to_folder: i.png = mask * 255, metadata.csv without a final newline.
  void WriteFolder(const std::string& stem, const std::vector<cv::Mat1b>& masks) {
    const auto dir = root_ / stem;
    std::filesystem::create_directories(dir);
    std::ofstream csv(dir / "metadata.csv");
    csv << "id,area,bbox_x0,bbox_y0,bbox_w,bbox_h,point_input_x,point_input_y,predicted_iou,stability_score,"
           "crop_box_x0,crop_box_y0,crop_box_w,crop_box_h";
    for (std::size_t i = 0; i < masks.size(); ++i) {
      cv::imwrite((dir / (std::to_string(i) + ".png")).string(), masks[i]);
      csv << "\n" << i << "," << cv::countNonZero(masks[i]) << "," << SamBox(masks[i]) << ",10.625,12.5,"
          << (i == 0 ? "0.9712345" : "0.8861") << "," << (i == 0 ? "0.98" : "0.9533") << ",0,0,40,30";
    }
  }
  nlohmann::json Annotation(const cv::Mat1b& m, bool compressed, float iou) {
    const Rle rle = EncodeRle(m);
    const cv::Rect r = cv::boundingRect(m);
    nlohmann::json counts = compressed ? nlohmann::json(EncodeRleString(rle.counts)) : nlohmann::json(rle.counts);
    return {{"segmentation", {{"size", {m.rows, m.cols}}, {"counts", counts}}},
            {"area", cv::countNonZero(m)},
            {"bbox", {r.x, r.y, r.width - 1, r.height - 1}},
            {"predicted_iou", iou},
            {"point_coords", {{10.0, 12.0}}},
            {"stability_score", 0.97},
            {"crop_box", {0, 0, 40, 30}}};
  }
  void WriteJson(const std::string& stem, const nlohmann::json& doc) { std::ofstream(root_ / (stem + ".json")) << doc.dump(); }
  std::string ErrorOf(const std::string& image, int width = 40, int height = 30) {
    try {
      ImportSamMasks(root_, image, width, height);
    } catch (const DataError& e) {
      return e.what();
    }
    return "";
  }

  std::filesystem::path root_;
  cv::Mat1b a_, b_;
};

TEST_F(SamImport, FolderFormIsImportedExactly) {
  WriteFolder("view_00", {a_, b_});
  const MaskSet set = ImportSamMasks(root_, "view_00.png", 40, 30);
  EXPECT_EQ(set.image, "view_00.png");
  ASSERT_EQ(set.masks.size(), 2u);
  EXPECT_EQ(cv::countNonZero(set.masks[0].pixels != a_), 0);
  EXPECT_EQ(cv::countNonZero(set.masks[1].pixels != b_), 0);
  EXPECT_EQ(set.masks[1].area, 17 * 9);
  EXPECT_EQ(set.masks[1].bbox, cv::Rect(20, 3, 17, 9));  // our tight box
  EXPECT_EQ(set.masks[0].predicted_iou, 0.9712345f);
  EXPECT_EQ(set.masks[1].stability_score, 0.9533f);
  EXPECT_EQ(set.masks[0].level, 0);
}

TEST_F(SamImport, RleJsonFormBothCountEncodingsImportedExactly) {
  WriteJson("view_01", nlohmann::json::array({Annotation(a_, true, 0.91f), Annotation(b_, false, 0.5f)}));
  const MaskSet set = ImportSamMasks(root_, "images/view_01.png", 40, 30);
  ASSERT_EQ(set.masks.size(), 2u);
  EXPECT_EQ(cv::countNonZero(set.masks[0].pixels != a_), 0);
  EXPECT_EQ(cv::countNonZero(set.masks[1].pixels != b_), 0);
  EXPECT_EQ(set.masks[0].predicted_iou, 0.91f);
  EXPECT_EQ(set.masks[1].stability_score, 0.97f);
}

TEST_F(SamImport, RefusesBadOutputsNamingTheFile) {
  EXPECT_NE(ErrorOf("none.png").find("no SAM output for image none.png"), std::string::npos);
  // A mask of the wrong size.
  WriteFolder("small", {cv::Mat1b::zeros(30, 41)});
  EXPECT_NE(ErrorOf("small.png").find("small/0.png: mask is 41x30, the image small.png is 40x30"), std::string::npos)
      << ErrorOf("small.png");
  WriteJson("small_rle", nlohmann::json::array({Annotation(cv::Mat1b::zeros(31, 40), true, 0.9f)}));
  EXPECT_NE(ErrorOf("small_rle.png").find("small_rle.json: annotation 0: mask is 40x31"), std::string::npos)
      << ErrorOf("small_rle.png");
  // Empty mask sets.
  WriteFolder("empty", {});
  EXPECT_NE(ErrorOf("empty.png").find("empty/metadata.csv: lists no masks (empty mask set)"), std::string::npos);
  WriteJson("empty_rle", nlohmann::json::array());
  EXPECT_NE(ErrorOf("empty_rle.png").find("empty_rle.json: lists no masks"), std::string::npos);
  // Metadata that disagrees with the pixels.
  WriteFolder("wrong_area", {a_});
  cv::imwrite((root_ / "wrong_area/0.png").string(), b_);
  EXPECT_NE(ErrorOf("wrong_area.png").find("metadata.csv: row 2: area"), std::string::npos) << ErrorOf("wrong_area.png");
  auto bad_box = Annotation(a_, true, 0.9f);
  bad_box["bbox"][2] = 100;
  WriteJson("bad_box", nlohmann::json::array({bad_box}));
  EXPECT_NE(ErrorOf("bad_box.png").find("bbox does not match"), std::string::npos);
  auto bad_rle = Annotation(a_, true, 0.9f);
  bad_rle["segmentation"]["counts"] = "1";
  WriteJson("bad_rle", nlohmann::json::array({bad_rle}));
  EXPECT_NE(ErrorOf("bad_rle.png").find("bad_rle.json: annotation 0: bad RLE"), std::string::npos) << ErrorOf("bad_rle.png");
  std::filesystem::create_directories(root_ / "not_sam");
  std::ofstream(root_ / "not_sam/metadata.csv") << "a,b\n1,2";
  EXPECT_NE(ErrorOf("not_sam.png").find("header lacks the column 'id'"), std::string::npos);
}

}  // namespace
}  // namespace pugs::masks
