// Test fixture: source points on the shipped stool sample whose parts are known exactly,
// made by back-projecting ground-truth depth at pixels well inside one part, and their
// visibility from the ground-truth depth of every view (no reconstruction needed).
#pragma once

#include <opencv2/imgcodecs.hpp>

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "pugs/core/gaussian_point.h"
#include "pugs/filters/source_visibility.h"
#include "pugs/io/scene.h"
#include "pugs/vlm/materials.h"

namespace pugs::clip::test {

inline const std::filesystem::path kStool = std::filesystem::path(PUGS_SOURCE_DIR) / "samples/scenes/pugs_stool_0002";

struct LabelledSources {
  GaussianCloud cloud;
  std::vector<int> part;  ///< Ground-truth part id per point.
  filters::SourceVisibility visibility;
};

inline cv::Mat ReadGt(const std::string& kind, const std::string& image) {
  return cv::imread((kStool / "gt" / kind / (std::filesystem::path(image).stem().string() + ".png")).string(),
                    cv::IMREAD_UNCHANGED);
}

/// \brief `per_part` points of each of the stool's 3 parts, taken from the views in order
/// (pixels whose 5x5 neighbourhood has one label), visible in each view where the gt depth at
/// the projection agrees within 5 mm and the label there is the same part.
inline LabelledSources MakeStoolSources(const io::Scene& scene, int per_part) {
  LabelledSources out;
  std::map<int, int> taken;
  for (std::size_t sv = 0; sv < scene.views.size(); ++sv) {
    const io::View& v0 = scene.views[sv];
    const cv::Mat depth = ReadGt("depth", v0.name), labels = ReadGt("part", v0.name);
    const Rigid3d world_from_cam = v0.cam_from_world.inverse();
    for (int i = 40; i < depth.rows - 40; i += 3) {
      for (int j = 40; j < depth.cols - 40; j += 3) {
        const int label = labels.at<unsigned char>(i, j);
        if (label == 0 || taken[label] >= per_part || depth.at<std::uint16_t>(i, j) == 0) continue;
        bool uniform = true;
        for (int di = -2; di <= 2; ++di)
          for (int dj = -2; dj <= 2; ++dj) uniform &= labels.at<unsigned char>(i + di, j + dj) == label;
        if (!uniform) continue;
        const double z = depth.at<std::uint16_t>(i, j) * 1e-4;
        const Eigen::Vector3d cam((j + 0.5 - v0.camera.cx()) / v0.camera.fx() * z,
                                  (i + 0.5 - v0.camera.cy()) / v0.camera.fy() * z, z);
        const Eigen::Vector3d w = world_from_cam * cam;
        GaussianPoint p;
        p.x = static_cast<float>(w.x());
        p.y = static_cast<float>(w.y());
        p.z = static_cast<float>(w.z());
        out.cloud.push_back(p);
        out.part.push_back(label);
        ++taken[label];
      }
    }
    if (taken[1] >= per_part && taken[2] >= per_part && taken[3] >= per_part) break;
  }
  out.visibility.mode = filters::kVisibilityModeRenderedDepth;
  out.visibility.tolerance_m = 0.005;
  out.visibility.views_of_point.resize(out.cloud.size());
  for (std::size_t v = 0; v < scene.views.size(); ++v) {
    const io::View& view = scene.views[v];
    out.visibility.views.push_back(view.name);
    const cv::Mat d = ReadGt("depth", view.name), l = ReadGt("part", view.name);
    for (std::size_t k = 0; k < out.cloud.size(); ++k) {
      const auto& p = out.cloud[k];
      const Eigen::Vector3d x = view.cam_from_world * Eigen::Vector3d(p.x, p.y, p.z);
      if (x.z() <= 0) continue;
      const int col = static_cast<int>(std::floor(view.camera.fx() * x.x() / x.z() + view.camera.cx()));
      const int row = static_cast<int>(std::floor(view.camera.fy() * x.y() / x.z() + view.camera.cy()));
      if (col < 0 || row < 0 || col >= d.cols || row >= d.rows) continue;
      if (std::abs(d.at<std::uint16_t>(row, col) * 1e-4 - x.z()) < 0.005 && l.at<unsigned char>(row, col) == out.part[k])
        out.visibility.views_of_point[k].push_back(static_cast<std::uint32_t>(v));
    }
  }
  return out;
}

/// \brief The stool's candidates as a materials.json document would give them.
inline vlm::MaterialsDocument StoolMaterials() {
  vlm::MaterialsDocument doc;
  doc.answer.description = "a stool";
  auto add = [&](const char* name, double lo, double hi) {
    vlm::Material m;
    m.name = name;
    m.density_kg_m3 = {lo, hi};
    doc.answer.materials.push_back(m);
  };
  add("wood", 650, 900);
  add("steel", 7500, 8100);
  add("rubber", 900, 1300);
  doc.answer.pure_volume_m3 = 0.002768;
  doc.provenance.source = "table";
  return doc;
}

}  // namespace pugs::clip::test
