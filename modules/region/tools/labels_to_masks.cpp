// labels_to_masks LABEL_DIR OUT_MASKS [--no-union]: turns per-view label images (8/16-bit PNG,
// 0 = background, every other value one region; e.g. a sample's gt/part/) into a pugs mask
// folder: one mask per label value present, plus the union of all labels (the whole object),
// as a coarser level. Used for the ground-truth-mask upper bound in docs/region.md.
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <filesystem>
#include <iostream>
#include <map>
#include <string>

#include "pugs/masks/mask_set.h"

int main(int argc, char** argv) {
  if (argc < 3) {
    std::cerr << "usage: labels_to_masks LABEL_DIR OUT_MASKS [--no-union]\n";
    return 2;
  }
  const bool with_union = !(argc > 3 && std::string(argv[3]) == "--no-union");
  try {
    std::vector<std::filesystem::path> files;
    for (const auto& e : std::filesystem::directory_iterator(argv[1]))
      if (e.path().extension() == ".png") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    std::vector<pugs::masks::MaskSet> sets;
    for (const auto& f : files) {
      const cv::Mat labels = cv::imread(f.string(), cv::IMREAD_ANYDEPTH | cv::IMREAD_GRAYSCALE);
      if (labels.empty()) throw std::runtime_error(f.string() + ": cannot read");
      cv::Mat1i l;
      labels.convertTo(l, CV_32S);
      pugs::masks::MaskSet set;
      set.image = f.filename().string();
      set.width = l.cols;
      set.height = l.rows;
      std::map<int, cv::Mat1b> by_label;
      for (int y = 0; y < l.rows; ++y)
        for (int x = 0; x < l.cols; ++x) {
          const int v = l(y, x);
          if (v == 0) continue;
          auto it = by_label.find(v);
          if (it == by_label.end()) it = by_label.emplace(v, cv::Mat1b(l.rows, l.cols, uchar(0))).first;
          it->second(y, x) = 255;
        }
      if (with_union && by_label.size() > 1) set.masks.push_back(pugs::masks::MakeMask(l != 0, 1.f, 1.f, 0));
      for (const auto& [v, m] : by_label) set.masks.push_back(pugs::masks::MakeMask(m, 1.f, 1.f, 1));
      sets.push_back(std::move(set));
    }
    pugs::masks::WriteMaskSets(argv[2], sets,
                               {{"provider", "labels"}, {"options", {{"labels", argv[1]}, {"union", with_union}}}});
    std::cerr << sets.size() << " mask sets written to " << argv[2] << "\n";
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
