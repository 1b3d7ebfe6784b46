// Classic masks on the shipped samples against the ground-truth part images: how pure each mask
// is (fraction of its pixels in its majority part) and how many ground-truth parts some mask
// recovers. Prints the numbers docs/masks.md reports.
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <algorithm>
#include <map>

#include "pugs/io/image.h"
#include "pugs/io/scene.h"
#include "pugs/masks/classic.h"

namespace pugs::masks {
namespace {

struct Agreement {
  double purity = 0;                    // sum of majority-part pixels / sum of mask pixels on the object
  std::map<int, double> purity_level;   // same, per level
  std::map<int, std::pair<int, int>> covered;  // part -> (views where it is covered, views where it is visible)
  double masks_per_view = 0;
};

// Every 4th view keeps the test fast; PUGS_MASKS_ALL_VIEWS=1 measures all 48 (docs/masks.md).
const int kViewStep = std::getenv("PUGS_MASKS_ALL_VIEWS") ? 1 : 4;

Agreement Measure(const std::string& sample, int view_step) {
  const auto root = std::filesystem::path(PUGS_SOURCE_DIR) / "samples/scenes" / sample;
  const io::Scene scene = io::LoadScene(root);
  Agreement result;
  double majority = 0, total = 0;
  std::map<int, std::pair<double, double>> by_level;
  int views = 0, masks_total = 0;
  for (std::size_t v = 0; v < scene.views.size(); v += view_step) {
    const io::View& view = scene.views[v];
    const io::Image image = io::LoadViewImage(view);
    const auto masks = ClassicMasks(image.rgb, image.alpha, ClassicOptions{});
    const cv::Mat part = cv::imread((root / "gt/part" / view.name).string(), cv::IMREAD_UNCHANGED);
    EXPECT_EQ(part.type(), CV_8UC1);
    double max_part = 0;
    cv::minMaxLoc(part, nullptr, &max_part);
    std::vector<std::vector<int>> overlap(masks.size());
    for (std::size_t m = 0; m < masks.size(); ++m) {
      overlap[m].assign(static_cast<int>(max_part) + 1, 0);
      for (int y = 0; y < part.rows; ++y)
        for (int x = 0; x < part.cols; ++x)
          if (masks[m].pixels(y, x)) ++overlap[m][part.at<uchar>(y, x)];
      int best = 0, on_object = 0;
      for (int p = 1; p <= max_part; ++p) {
        best = std::max(best, overlap[m][p]);
        on_object += overlap[m][p];
      }
      majority += best;
      total += on_object;
      by_level[masks[m].level].first += best;
      by_level[masks[m].level].second += on_object;
    }
    for (int p = 1; p <= max_part; ++p) {
      const int part_area = cv::countNonZero(part == p);
      if (part_area < 20) continue;
      ++result.covered[p].second;
      // Covered: masks whose majority part is p, each >= 90 % inside p, together cover half of p.
      cv::Mat1b covered = cv::Mat1b::zeros(part.size());
      for (std::size_t m = 0; m < masks.size(); ++m) {
        const int majority = static_cast<int>(std::max_element(overlap[m].begin() + 1, overlap[m].end()) - overlap[m].begin());
        if (majority == p && overlap[m][p] >= 0.9 * masks[m].area) covered |= masks[m].pixels;
      }
      if (cv::countNonZero(covered & (part == p)) >= 0.5 * part_area) ++result.covered[p].first;
    }
    ++views;
    masks_total += static_cast<int>(masks.size());
  }
  result.purity = majority / std::max(total, 1.0);
  for (const auto& [level, sums] : by_level) result.purity_level[level] = sums.first / std::max(sums.second, 1.0);
  result.masks_per_view = masks_total / std::max(views * 1.0, 1.0);
  std::printf("%s: %d views, %.1f masks/view, purity %.4f (", sample.c_str(), views, result.masks_per_view,
              result.purity);
  for (const auto& [level, purity] : result.purity_level) std::printf(" level %d: %.4f", level, purity);
  std::printf(" ); parts covered (pure masks cover >= 50 %% of the part):");
  for (const auto& [p, c] : result.covered) std::printf(" part %d %d/%d", p, c.first, c.second);
  std::printf("\n");
  return result;
}

TEST(ClassicMasksOnSamples, StoolPartsAreSeparated) {
  const Agreement a = Measure("pugs_stool_0002", kViewStep);
  EXPECT_GT(a.purity, 0.97);
  EXPECT_GT(a.covered.at(1).first, 0.9 * a.covered.at(1).second);  // seat
  EXPECT_GT(a.covered.at(2).first, 0.9 * a.covered.at(2).second);  // legs (46/47 over all views)
}

TEST(ClassicMasksOnSamples, PanPartsAreSeparated) {
  const Agreement a = Measure("pugs_pan_0003", kViewStep);
  EXPECT_GT(a.purity, 0.92);  // the dark body and the black handle meet with little contrast
  EXPECT_GT(a.covered.at(1).first, 0.8 * a.covered.at(1).second);  // body (42/48 over all views)
  EXPECT_GT(a.covered.at(2).first, 0.7 * a.covered.at(2).second);  // handle (40/47)
}

TEST(ClassicMasksOnSamples, MugIsOnePart) {
  const Agreement a = Measure("pugs_mug_0001", kViewStep);
  EXPECT_GT(a.purity, 0.999);
  EXPECT_GT(a.covered.at(1).first, 0.5 * a.covered.at(1).second);
}

}  // namespace
}  // namespace pugs::masks
