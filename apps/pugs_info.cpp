// pugs_info: describe a Gaussian cloud (PCD, PLY, splat), a scene or an ABO-500-layout dataset.
#include <nlohmann/json.hpp>
#include <pcl/PCLPointCloud2.h>
#include <pcl/io/pcd_io.h>

#include <iostream>

#include "pugs/core/app.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/io/gaussian_io.h"
#include "pugs/io/image.h"
#include "pugs/io/scene.h"

namespace {

using json = nlohmann::ordered_json;

json DescribeCloud(const std::filesystem::path& path) {
  pugs::TicToc timer;
  pugs::LogHighlight("Loading " + path.string());
  const pugs::GaussianCloud cloud = pugs::io::LoadGaussians(path);
  timer.LogDone(cloud.size(), "points");
  json info;
  info["file"] = path.string();
  info["kind"] = "gaussians";
  info["points"] = cloud.size();
  if (path.extension() == ".pcd") {
    pcl::PCLPointCloud2 header;
    pcl::PCDReader reader;
    reader.readHeader(path.string(), header);
    json fields = json::array();
    for (const auto& f : header.fields) fields.push_back(f.name + (f.count > 1 ? "[" + std::to_string(f.count) + "]" : ""));
    info["fields"] = fields;
  } else if (path.extension() == ".ply" || path.extension() == ".PLY") {
    info["fields"] = pugs::io::PlyVertexProperties(path);
  }
  if (cloud.empty()) return info;
  Eigen::Vector3f lo = cloud[0].getVector3fMap(), hi = lo;
  double opacity_sum = 0, opaque = 0, with_material = 0, with_feature = 0;
  Eigen::ArrayXd log_scales(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const auto& p = cloud[i];
    lo = lo.cwiseMin(p.getVector3fMap());
    hi = hi.cwiseMax(p.getVector3fMap());
    const float o = pugs::ActivatedOpacity(p);
    opacity_sum += o;
    opaque += o > 0.95f;
    with_material += p.material != pugs::kNoMaterial;
    bool feature = false;
    for (float f : p.feat) feature = feature || f != 0.0f;
    with_feature += feature;
    log_scales[i] = (p.scale[0] + p.scale[1] + p.scale[2]) / 3.0;
  }
  std::sort(log_scales.data(), log_scales.data() + log_scales.size());
  info["bbox_min"] = {lo.x(), lo.y(), lo.z()};
  info["bbox_max"] = {hi.x(), hi.y(), hi.z()};
  info["bbox_diagonal"] = (hi - lo).norm();
  info["sh_degree_used"] = pugs::UsedShDegree(cloud);
  info["mean_opacity"] = opacity_sum / cloud.size();
  info["opaque_fraction"] = opaque / cloud.size();
  info["median_scale"] = std::exp(log_scales[log_scales.size() / 2]);
  info["with_material"] = with_material;
  info["with_region_feature"] = with_feature;
  return info;
}

json DescribeScene(const std::filesystem::path& path) {
  pugs::TicToc timer;
  pugs::LogHighlight("Loading scene " + path.string());
  const pugs::io::Scene scene = pugs::io::LoadScene(path);
  timer.LogDone(scene.views.size(), "views");
  json info;
  info["scene"] = path.string();
  info["kind"] = "scene";
  info["format"] = scene.source_format;
  info["views"] = scene.views.size();
  info["sparse_points"] = scene.points.size();
  std::map<std::string, int> camera_counts;
  Eigen::Vector3d centre_sum = Eigen::Vector3d::Zero();
  int distorted = 0;
  for (const auto& view : scene.views) {
    const auto& c = view.camera;
    char buffer[160];
    std::snprintf(buffer, sizeof(buffer), "%dx%d fx=%.2f fy=%.2f cx=%.2f cy=%.2f", c.width, c.height, c.fx(), c.fy(),
                  c.cx(), c.cy());
    camera_counts[buffer]++;
    centre_sum += pugs::CameraCentre(view.cam_from_world);
    distorted += view.distorted_camera.has_value();
  }
  json cameras = json::array();
  for (const auto& [text, count] : camera_counts) cameras.push_back({{"intrinsics", text}, {"views", count}});
  info["cameras"] = cameras;
  info["distorted_views"] = distorted;
  const Eigen::Vector3d mean_centre = centre_sum / std::max<std::size_t>(1, scene.views.size());
  double radius = 0;
  for (const auto& view : scene.views) radius += (pugs::CameraCentre(view.cam_from_world) - mean_centre).norm();
  info["camera_centre_mean"] = {mean_centre.x(), mean_centre.y(), mean_centre.z()};
  info["camera_mean_distance_from_centre"] = radius / std::max<std::size_t>(1, scene.views.size());
  if (!scene.views.empty()) {
    const pugs::io::Image first = pugs::io::LoadImage(scene.views.front().image_path);
    info["first_image"] = scene.views.front().image_path.string();
    info["alpha_masks"] = first.has_alpha();
  }
  return info;
}

json DescribeDataset(const std::filesystem::path& path) {
  const pugs::io::Dataset dataset = pugs::io::LoadDataset(path);
  json info;
  info["dataset"] = path.string();
  info["kind"] = "dataset";
  info["scenes"] = dataset.scene_ids;
  int with_mass = 0;
  for (const auto& id : dataset.scene_ids) with_mass += dataset.MassKg(id).has_value();
  info["scenes_with_ground_truth_mass"] = with_mass;
  for (const auto& [split, ids] : dataset.splits) info["splits"][split] = ids.size();
  return info;
}

void PrintHuman(const json& info, int indent = 0) {
  for (const auto& [key, value] : info.items()) {
    std::cout << std::string(indent, ' ') << key << ": ";
    if (value.is_object()) {
      std::cout << "\n";
      PrintHuman(value, indent + 2);
    } else if (value.is_array() && !value.empty() && value[0].is_object()) {
      std::cout << "\n";
      for (const auto& item : value) {
        std::cout << std::string(indent + 2, ' ') << "- " << item.dump() << "\n";
      }
    } else {
      std::cout << (value.is_string() ? value.get<std::string>() : value.dump()) << "\n";
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  pugs::App app({"pugs_info", "Describe a Gaussian cloud (.pcd, .ply, .splat), a scene or an ABO-500-layout dataset.",
                 "pugs_info INPUT [options]", "pugs_info samples/scenes/pugs_mug_0001 --json"});
  std::string input;
  bool as_json = false;
  app.cli().add_option("input", input, "Cloud file, scene folder / transforms.json, or dataset root")->required();
  app.cli().add_flag("--json", as_json, "Print machine-readable JSON on stdout");
  return app.Run(argc, argv, [&] {
    const std::filesystem::path path(input);
    json info;
    if (std::filesystem::is_directory(path) && std::filesystem::is_directory(path / "scenes")) {
      info = DescribeDataset(path);
    } else if (std::filesystem::is_directory(path) || path.extension() == ".json") {
      info = DescribeScene(path);
    } else {
      info = DescribeCloud(path);
    }
    if (as_json) std::cout << info.dump(2) << "\n";
    else PrintHuman(info);
  });
}
