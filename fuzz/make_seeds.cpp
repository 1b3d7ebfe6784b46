// Writes the generated part of the fuzz seed corpora: small valid files made by pugs' own
// writers (so the seeds are exactly what the pipeline produces), one folder per target.
// Usage: fuzz_make_seeds OUT_DIR   (scripts/fuzz.sh adds the shipped fixtures beside them)
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "fuzz_util.h"
#include "pugs/core/atomic_file.h"
#include "pugs/filters/source_visibility.h"
#include "pugs/io/colmap.h"
#include "pugs/io/gaussian_io.h"
#include "pugs/masks/mask_set.h"
#include "pugs/vlm/materials.h"

namespace fs = std::filesystem;

namespace {

std::string Slurp(const fs::path& p) { return pugs::ReadTextFile(p); }

void Put(const fs::path& file, const std::string& bytes) {
  fs::create_directories(file.parent_path());
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out << bytes;
}

std::string Join(const fs::path& folder, std::initializer_list<const char*> names) {
  std::string all;
  bool first = true;
  for (const char* name : names) {
    if (!first) all += pugs::fuzz::kFileMarker;
    first = false;
    all += Slurp(folder / name);
  }
  return all;
}

pugs::GaussianCloud SmallCloud(int n, bool physics) {
  pugs::GaussianCloud cloud;
  for (int i = 0; i < n; ++i) {
    pugs::GaussianPoint p;
    p.x = 0.1f * i;
    p.y = -0.2f * i;
    p.z = 0.05f * i * i;
    for (int c = 0; c < 3; ++c) p.f_dc[c] = 0.3f * (c - i);
    for (int k = 0; k < 3 * pugs::kShRestCoefficients; ++k) p.f_rest[k] = (i == 1 ? 0.01f * k : 0.0f);
    p.opacity = 0.5f * i - 1.0f;
    for (int c = 0; c < 3; ++c) p.scale[c] = -3.0f - 0.1f * c;
    p.rot[0] = 1.0f;
    p.rot[1] = 0.1f * i;
    if (physics) {
      p.material = static_cast<std::uint32_t>(i % 2);
      p.mat_prob[0] = 0.7f;
      p.mat_prob[1] = 0.3f;
      p.density[0] = 900.0f;
      p.density[1] = 1100.0f;
    }
    cloud.push_back(p);
  }
  return cloud;
}

pugs::io::ColmapModel SmallModel() {
  using namespace pugs::io;
  ColmapModel model;
  Camera pinhole = Camera::Pinhole(64, 48, 50.0, 51.0, 32.0, 24.0);
  pinhole.camera_id = 1;
  Camera radial;
  radial.camera_id = 2;
  radial.model = CameraModel::kOpenCv;
  radial.width = 64;
  radial.height = 48;
  radial.params = {50.0, 50.0, 32.0, 24.0, 0.01, -0.002, 0.0005, 0.0};
  model.cameras[1] = pinhole;
  model.cameras[2] = radial;
  for (std::uint32_t id = 1; id <= 2; ++id) {
    ColmapImage image;
    image.image_id = id;
    image.camera_id = id;
    image.name = "view_" + std::to_string(id) + ".png";
    image.cam_from_world_qvec = Eigen::Vector4d(0.9, 0.1 * id, 0.0, 0.1).normalized();
    image.cam_from_world_tvec = Eigen::Vector3d(0.1, -0.2, 2.0 + id);
    image.points2D.emplace_back(10.5, 11.5);
    image.points2D.emplace_back(20.0, 30.0);
    image.point3D_ids = {1, kInvalidPoint3DId};
    model.images[id] = image;
  }
  ColmapPoint3D point;
  point.point3D_id = 1;
  point.xyz = Eigen::Vector3d(0.1, 0.2, 0.3);
  point.rgb[0] = 200;
  point.error = 0.5;
  point.track = {{1, 0}, {2, 0}};
  model.points3D[1] = point;
  return model;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: fuzz_make_seeds OUT_DIR\n";
    return 2;
  }
  const fs::path out = argv[1];
  const fs::path work = out / ".work";
  fs::remove_all(work);
  fs::create_directories(work);
  try {
    // PCD: every encoding, with and without physics fields, one and three points.
    int k = 0;
    for (auto enc : {pugs::io::PcdEncoding::kAscii, pugs::io::PcdEncoding::kBinary,
                     pugs::io::PcdEncoding::kBinaryCompressed}) {
      for (int n : {1, 3}) {
        const fs::path f = work / ("c" + std::to_string(k) + ".pcd");
        pugs::io::SaveGaussianPcd(f, SmallCloud(n, k % 2 == 0), enc);
        Put(out / "pcd" / ("seed_" + std::to_string(k++) + ".pcd"), Slurp(f));
      }
    }
    // PLY: ascii and binary, SH degree 0 and 1, with and without normals.
    k = 0;
    for (bool binary : {false, true}) {
      for (int degree : {0, 1}) {
        pugs::io::PlyWriteOptions options;
        options.binary = binary;
        options.sh_degree = degree;
        options.write_normals = degree == 0;
        options.comment = "fuzz seed";
        const fs::path f = work / ("c" + std::to_string(k) + ".ply");
        pugs::io::SaveGaussianPly(f, SmallCloud(2, false), options);
        Put(out / "ply" / ("seed_" + std::to_string(k++) + ".ply"), Slurp(f));
      }
    }
    // COLMAP: the three files of one model, joined with the marker.
    const auto model = SmallModel();
    pugs::io::WriteColmapModelBinary(model, work / "bin");
    pugs::io::WriteColmapModelText(model, work / "txt");
    Put(out / "colmap_bin" / "seed_0", Join(work / "bin", {"cameras.bin", "images.bin", "points3D.bin"}));
    Put(out / "colmap_txt" / "seed_0", Join(work / "txt", {"cameras.txt", "images.txt", "points3D.txt"}));
    // materials.json: a full document and a minimal one.
    pugs::vlm::MaterialsDocument doc;
    doc.answer.description = "a ceramic mug";
    pugs::vlm::Material ceramic;
    ceramic.name = "ceramic";
    ceramic.density_kg_m3 = {2000, 2500};
    ceramic.youngs_modulus_gpa = pugs::vlm::Range{50, 70};
    ceramic.hardness_shore = pugs::vlm::Range{180, 190};
    ceramic.friction = pugs::vlm::Range{0.4, 0.6};
    ceramic.thickness_m = pugs::vlm::Range{0.003, 0.005};
    doc.answer.materials = {ceramic};
    doc.answer.pure_volume_m3 = 2.1e-4;
    doc.provenance.source = "response-file";
    doc.provenance.response_file = "answer.json";
    doc.provenance.temperature = 0.0;
    doc.provenance.seed = 7;
    doc.provenance.warnings = {"fuzz seed"};
    Put(out / "materials_json" / "seed_0.json", pugs::vlm::MaterialsDocumentToJson(doc));
    doc.answer.materials[0].youngs_modulus_gpa.reset();
    doc.answer.pure_volume_m3.reset();
    Put(out / "materials_json" / "seed_1.json", pugs::vlm::MaterialsDocumentToJson(doc));
    // Model answers in the shapes the parser accepts.
    Put(out / "answer" / "seed_0.txt",
        "Here is my answer:\n```json\n{\"description\": \"mug\", \"materials\": [{\"name\": "
        "\"ceramic\", \"density\": \"2000-2500 kg/m^3\", \"youngs_modulus\": \"50 to 70 GPa\", "
        "\"hardness\": \"60 Shore D\", \"friction\": [0.4, 0.6], \"thickness_m\": 0.004}], "
        "\"pure_volume\": \"0.21 L\"}\n```\n");
    Put(out / "answer" / "seed_1.txt", "(ceramic: 2-2.5 g/cm^3);(steel: 7,800 – 8,000 kg/m³)");
    Put(out / "answer" / "seed_2.txt",
        "{\"materials\": [{\"name\": \"oak\", \"density_kg_m3\": [600, 900], "
        "\"thickness (mm)\": \"18\"}], \"pure_volume_m3\": 1.5e-3, \"provenance\": \"hand\"}");
    // Mask folder: masks.json, v/index.json, v/000.png.
    pugs::masks::MaskSet set;
    set.image = "v.png";
    set.width = 8;
    set.height = 6;
    cv::Mat1b pixels(6, 8, std::uint8_t(0));
    pixels(cv::Rect(2, 1, 3, 2)).setTo(255);
    set.masks.push_back(pugs::masks::MakeMask(pixels, 0.9f, 0.8f, 1));
    pugs::masks::WriteMaskSets(work / "masks", {set},
                               nlohmann::json{{"provider", "fuzz"}, {"options", nlohmann::json::object()}});
    Put(out / "mask_index" / "seed_0", Join(work / "masks", {"masks.json", "v/index.json", "v/000.png"}));
    // visibility.json
    pugs::filters::SourceVisibility vis;
    vis.views = {"a.png", "b.png"};
    vis.views_of_point = {{0, 1}, {0}, {}};
    vis.mode = pugs::filters::kVisibilityModeRenderedDepth;
    vis.tolerance_m = 0.0123;
    pugs::filters::WriteSourceVisibility(work / "visibility.json", vis);
    Put(out / "visibility" / "seed_0.json", Slurp(work / "visibility.json"));
  } catch (const std::exception& e) {
    std::cerr << "fuzz_make_seeds: " << e.what() << "\n";
    return 1;
  }
  fs::remove_all(work);
  return 0;
}
