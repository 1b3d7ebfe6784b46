#include "pugs/masks/classic.h"

#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc/slic.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <queue>
#include <set>
#include <stdexcept>
#include <unordered_map>

#include "pugs/core/options.h"

namespace pugs::masks {

bool ClassicOptions::Check() const {
  PUGS_CHECK_OPTION_GE(alpha_threshold, 0.0);
  PUGS_CHECK_OPTION_LE(alpha_threshold, 1.0);
  PUGS_CHECK_OPTION_GE(superpixel_size, 2);
  PUGS_CHECK_OPTION_GE(blur_sigma, 0.0);
  PUGS_CHECK_OPTION(!levels.empty(), "classic levels: at least one merge threshold");
  for (double level : levels) PUGS_CHECK_OPTION(level > 0.0, "classic levels must be > 0");
  PUGS_CHECK_OPTION(std::set<double>(levels.begin(), levels.end()).size() == levels.size(),
                    "classic levels must be distinct");
  PUGS_CHECK_OPTION_GE(colour_weight, 0.0);
  PUGS_CHECK_OPTION_GE(texture_weight, 0.0);
  PUGS_CHECK_OPTION_GE(min_area, 1);
  PUGS_CHECK_OPTION_GE(reference_side, 0);
  return true;
}

namespace {

struct Boundary {
  double sum = 0.0;  // sum of Lab distances over 4-neighbour pixel pairs across the boundary
  int count = 0;
};

struct Region {
  int size = 0;
  cv::Vec3d lab_sum = {0, 0, 0};
  double lightness_sq = 0.0;  // sum of L^2: the lightness spread is the texture term
  std::unordered_map<int, Boundary> neighbours;
  int version = 0;
  bool alive = true;
  cv::Vec3d Mean() const { return lab_sum / std::max(size, 1); }
  double LightnessSpread() const {
    const double mean = lab_sum[0] / std::max(size, 1);
    return std::sqrt(std::max(0.0, lightness_sq / std::max(size, 1) - mean * mean));
  }
};

struct Candidate {
  double cost;
  int a, b, version_a, version_b;
  bool operator>(const Candidate& other) const { return cost > other.cost; }
};

// The hierarchy over the initial superpixels: regions merge by increasing cost; small regions
// (below min_area) go first, into their cheapest neighbour.
class Merger {
 public:
  Merger(std::vector<Region> regions, double colour_weight, double texture_weight, int min_area)
      : regions_(std::move(regions)),
        parent_(regions_.size()),
        colour_weight_(colour_weight),
        texture_weight_(texture_weight),
        min_area_(min_area) {
    for (std::size_t i = 0; i < parent_.size(); ++i) parent_[i] = static_cast<int>(i);
    for (std::size_t a = 0; a < regions_.size(); ++a)
      for (const auto& [b, boundary] : regions_[a].neighbours)
        if (static_cast<int>(a) < b) Push(static_cast<int>(a), b);
  }

  /// Merges every pair cheaper than `threshold` (and every small region).
  void MergeBelow(double threshold) {
    while (!queue_.empty()) {
      const Candidate top = queue_.top();
      if (!Valid(top)) {
        queue_.pop();
        continue;
      }
      if (top.cost > threshold) return;
      queue_.pop();
      Merge(top.a, top.b);
    }
  }

  /// Current regions of at least min_area pixels: (id, size).
  std::vector<std::pair<int, int>> Regions() const {
    std::vector<std::pair<int, int>> out;
    for (std::size_t i = 0; i < regions_.size(); ++i)
      if (regions_[i].alive && regions_[i].size >= min_area_) out.emplace_back(static_cast<int>(i), regions_[i].size);
    return out;
  }
  /// Region id of every initial superpixel.
  std::vector<int> RegionOfSuperpixel() {
    std::vector<int> out(parent_.size());
    for (std::size_t i = 0; i < parent_.size(); ++i) out[i] = Find(static_cast<int>(i));
    return out;
  }

 private:
  int Find(int i) {
    while (parent_[i] != i) {
      parent_[i] = parent_[parent_[i]];
      i = parent_[i];
    }
    return i;
  }
  bool Valid(const Candidate& c) const {
    return regions_[c.a].alive && regions_[c.b].alive && regions_[c.a].version == c.version_a &&
           regions_[c.b].version == c.version_b;
  }
  double Cost(int a, int b) const {
    const Region& ra = regions_[a];
    const Region& rb = regions_[b];
    const Boundary& boundary = ra.neighbours.at(b);
    const double contrast = boundary.sum / std::max(boundary.count, 1);
    const double cost = contrast + colour_weight_ * cv::norm(ra.Mean() - rb.Mean()) +
                        texture_weight_ * std::abs(ra.LightnessSpread() - rb.LightnessSpread());
    // Small regions merge before anything else (most similar neighbour first).
    return std::min(ra.size, rb.size) < min_area_ ? cost - 1e9 : cost;
  }
  void Push(int a, int b) {
    queue_.push({Cost(a, b), a, b, regions_[a].version, regions_[b].version});
  }
  void Merge(int a, int b) {
    if (regions_[a].size < regions_[b].size) std::swap(a, b);  // a survives
    Region& ra = regions_[a];
    Region& rb = regions_[b];
    ra.size += rb.size;
    ra.lab_sum += rb.lab_sum;
    ra.lightness_sq += rb.lightness_sq;
    ra.neighbours.erase(b);
    for (const auto& [t, boundary] : rb.neighbours) {
      if (t == a) continue;
      Boundary& joined = ra.neighbours[t];
      joined.sum += boundary.sum;
      joined.count += boundary.count;
      regions_[t].neighbours.erase(b);
      regions_[t].neighbours[a] = joined;
    }
    rb.neighbours.clear();
    rb.alive = false;
    parent_[b] = a;
    ++ra.version;
    for (const auto& [t, boundary] : ra.neighbours) Push(a, t);
  }

  std::vector<Region> regions_;
  std::vector<int> parent_;
  double colour_weight_;
  double texture_weight_;
  int min_area_;
  std::priority_queue<Candidate, std::vector<Candidate>, std::greater<Candidate>> queue_;
};

}  // namespace

std::vector<Mask> ClassicMasks(const cv::Mat& rgb, const cv::Mat& alpha, const ClassicOptions& options) {
  if (rgb.empty() || rgb.type() != CV_32FC3) throw std::invalid_argument("ClassicMasks: rgb must be CV_32FC3");
  if (!alpha.empty() && (alpha.type() != CV_32FC1 || alpha.size() != rgb.size()))
    throw std::invalid_argument("ClassicMasks: alpha must be CV_32FC1 of the image's size");
  const int width = rgb.cols, height = rgb.rows;
  const double scale = options.reference_side > 0
                           ? std::max(1.0, double(std::max(width, height)) / options.reference_side)
                           : 1.0;
  const int superpixel_size = std::max(2, static_cast<int>(std::lround(options.superpixel_size * scale)));
  const int min_area = std::max(1, static_cast<int>(std::lround(options.min_area * scale * scale)));
  cv::Mat1b object = alpha.empty() ? cv::Mat1b(rgb.size(), 255) : cv::Mat1b(alpha >= options.alpha_threshold);
  std::vector<Mask> masks;
  if (cv::countNonZero(object) == 0) return masks;

  // Lab (L 0..100, a, b about -100..100) of the blurred image; background filled with the
  // object's mean colour so superpixel boundaries follow the object's own edges.
  cv::Mat smooth = rgb.clone();
  const cv::Scalar mean_rgb = cv::mean(rgb, object);
  smooth.setTo(mean_rgb, ~object);
  if (options.blur_sigma > 0) cv::GaussianBlur(smooth, smooth, cv::Size(), options.blur_sigma);
  cv::Mat lab;
  cv::cvtColor(smooth, lab, cv::COLOR_RGB2Lab);

  cv::Mat lab8;
  cv::Mat rgb8;
  cv::Mat filled = rgb.clone();
  filled.setTo(mean_rgb, ~object);
  filled.convertTo(rgb8, CV_8UC3, 255.0);
  cv::cvtColor(rgb8, lab8, cv::COLOR_RGB2Lab);
  auto slic = cv::ximgproc::createSuperpixelSLIC(lab8, cv::ximgproc::SLICO, superpixel_size);
  slic->iterate(10);
  slic->enforceLabelConnectivity();
  cv::Mat1i labels;
  slic->getLabels(labels);

  // Initial regions: superpixels restricted to the object, renumbered densely.
  std::unordered_map<int, int> dense;
  cv::Mat1i region(height, width, -1);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      if (object(y, x)) region(y, x) = dense.emplace(labels(y, x), static_cast<int>(dense.size())).first->second;
  std::vector<Region> regions(dense.size());
  const cv::Mat3f& lab3 = reinterpret_cast<const cv::Mat3f&>(lab);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const int r = region(y, x);
      if (r < 0) continue;
      const cv::Vec3f c = lab3(y, x);
      regions[r].size += 1;
      regions[r].lab_sum += cv::Vec3d(c[0], c[1], c[2]);
      regions[r].lightness_sq += double(c[0]) * c[0];
      auto link = [&](int yy, int xx) {
        const int s = region(yy, xx);
        if (s < 0 || s == r) return;
        const double d = cv::norm(c - lab3(yy, xx));
        for (auto [u, v] : {std::pair{r, s}, std::pair{s, r}}) {
          Boundary& boundary = regions[u].neighbours[v];
          boundary.sum += d;
          boundary.count += 1;
        }
      };
      if (x + 1 < width) link(y, x + 1);
      if (y + 1 < height) link(y + 1, x);
    }
  }

  // Cut the hierarchy fine to coarse, then emit coarse to fine, each distinct region once.
  std::vector<double> thresholds = options.levels;
  std::sort(thresholds.begin(), thresholds.end());
  Merger merger(std::move(regions), options.colour_weight, options.texture_weight, min_area);
  struct Cut {
    std::vector<int> region_of_superpixel;
    std::vector<std::pair<int, int>> regions;
  };
  std::vector<Cut> cuts;  // fine first
  for (double threshold : thresholds) {
    merger.MergeBelow(threshold);
    cuts.push_back({merger.RegionOfSuperpixel(), merger.Regions()});
  }
  std::reverse(cuts.begin(), cuts.end());  // coarse first

  int level = 0;
  if (options.object_mask) masks.push_back(MakeMask(object, 1.0f, 1.0f, level++));
  std::set<std::pair<int, int>> emitted;
  if (options.object_mask) {
    // The whole object as one region is the object mask already written.
    for (const Cut& cut : cuts)
      for (const auto& r : cut.regions)
        if (r.second == masks.front().area) emitted.insert(r);
  }
  for (const Cut& cut : cuts) {
    cv::Mat1i region_id(height, width, -1);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x)
        if (region(y, x) >= 0) region_id(y, x) = cut.region_of_superpixel[region(y, x)];
    for (const auto& r : cut.regions) {
      if (!emitted.insert(r).second) continue;
      masks.push_back(MakeMask(region_id == r.first, 1.0f, 1.0f, level));
    }
    ++level;
  }
  return masks;
}

}  // namespace pugs::masks
