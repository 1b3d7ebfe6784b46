#include "pugs/io/colmap.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "pugs/core/error.h"
#include "synthetic_scene.h"
#include "test_util.h"

namespace pugs::io {
namespace {

using testing::ReadBytes;
using testing::TempDir;
using testing::WriteBytes;

ColmapModel SyntheticModel() {
  ColmapModel model;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  // One camera of every model, with made-up but valid parameters.
  for (int id = 0; id <= 10; ++id) {
    Camera camera;
    camera.camera_id = id + 1;
    camera.model = static_cast<CameraModel>(id);
    camera.width = 640 + id;
    camera.height = 480;
    camera.params.resize(CameraModelParamCount(camera.model));
    for (std::size_t k = 0; k < camera.params.size(); ++k) camera.params[k] = k < 4 ? 300.0 + k : 0.01 * u(rng);
    model.cameras[camera.camera_id] = camera;
  }
  const Scene scene = testing::SyntheticScene(6);
  for (std::size_t i = 0; i < scene.views.size(); ++i) {
    ColmapImage image;
    image.image_id = static_cast<std::uint32_t>(10 * i + 3);  // sparse ids, not indices
    image.camera_id = static_cast<std::uint32_t>(1 + i % 11);
    image.name = "sub dir/" + scene.views[i].name;  // names may contain spaces and folders
    image.SetCamFromWorld(scene.views[i].cam_from_world);
    for (int k = 0; k < 5; ++k) {
      image.points2D.emplace_back(100 * u(rng) + 300, 100 * u(rng) + 200);
      image.point3D_ids.push_back(k == 2 ? kInvalidPoint3DId : static_cast<std::uint64_t>(k + 1));
    }
    model.images[image.image_id] = image;
  }
  for (std::uint64_t id = 1; id <= 5; ++id) {
    ColmapPoint3D point;
    point.point3D_id = id;
    point.xyz = Eigen::Vector3d(u(rng), u(rng), u(rng));
    point.rgb[0] = static_cast<std::uint8_t>(id * 40);
    point.error = 0.5 * static_cast<double>(id);
    point.track = {{3, static_cast<std::uint32_t>(id - 1)}, {13, 0}};
    model.points3D[id] = point;
  }
  return model;
}

void ExpectSameModel(const ColmapModel& a, const ColmapModel& b) {
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (const auto& [id, camera] : a.cameras) {
    const Camera& other = b.cameras.at(id);
    EXPECT_EQ(camera.model, other.model);
    EXPECT_EQ(camera.width, other.width);
    EXPECT_EQ(camera.params, other.params);  // exact: text uses 17 digits
  }
  ASSERT_EQ(a.images.size(), b.images.size());
  for (const auto& [id, image] : a.images) {
    const ColmapImage& other = b.images.at(id);
    EXPECT_EQ(image.name, other.name);
    EXPECT_EQ(image.camera_id, other.camera_id);
    EXPECT_EQ(image.cam_from_world_qvec, other.cam_from_world_qvec);
    EXPECT_EQ(image.cam_from_world_tvec, other.cam_from_world_tvec);
    EXPECT_EQ(image.point3D_ids, other.point3D_ids);
    ASSERT_EQ(image.points2D.size(), other.points2D.size());
    for (std::size_t k = 0; k < image.points2D.size(); ++k) EXPECT_EQ(image.points2D[k], other.points2D[k]);
  }
  ASSERT_EQ(a.points3D.size(), b.points3D.size());
  for (const auto& [id, point] : a.points3D) {
    const ColmapPoint3D& other = b.points3D.at(id);
    EXPECT_EQ(point.xyz, other.xyz);
    EXPECT_EQ(point.rgb[0], other.rgb[0]);
    EXPECT_EQ(point.error, other.error);
    ASSERT_EQ(point.track.size(), other.track.size());
    EXPECT_EQ(point.track[1].image_id, other.track[1].image_id);
  }
}

TEST(Colmap, BinaryAndTextRoundTripAndAgree) {
  TempDir dir("colmap_rt");
  const ColmapModel model = SyntheticModel();
  WriteColmapModelBinary(model, dir / "bin");
  WriteColmapModelText(model, dir / "txt");
  const ColmapModel from_bin = ReadColmapModelBinary(dir / "bin");
  const ColmapModel from_txt = ReadColmapModelText(dir / "txt");
  ExpectSameModel(model, from_bin);
  ExpectSameModel(model, from_txt);
  // bin -> txt -> bin is byte-identical.
  WriteColmapModelText(from_bin, dir / "txt2");
  WriteColmapModelBinary(ReadColmapModelText(dir / "txt2"), dir / "bin2");
  for (const char* f : {"cameras.bin", "images.bin", "points3D.bin"})
    EXPECT_EQ(ReadBytes(dir / "bin" / f), ReadBytes(dir / "bin2" / f)) << f;
  EXPECT_EQ(FindColmapModelFolder(dir / "bin"), dir / "bin");
}

TEST(Colmap, FindsModelInStandardProjectLayouts) {
  TempDir dir("colmap_find");
  WriteColmapModelText(SyntheticModel(), dir / "project" / "sparse" / "0");
  EXPECT_EQ(FindColmapModelFolder(dir / "project"), dir / "project" / "sparse" / "0");
  EXPECT_TRUE(FindColmapModelFolder(dir.path()).empty());
  EXPECT_THROW(ReadColmapModel(dir.path()), DataError);
}

TEST(ColmapBadInput, TruncatedBinaryDanglingCameraAndBadText) {
  TempDir dir("colmap_bad");
  const ColmapModel model = SyntheticModel();
  WriteColmapModelBinary(model, dir / "m");
  const std::string images = ReadBytes(dir / "m" / "images.bin");
  WriteBytes(dir / "m" / "images.bin", images.substr(0, images.size() - 7));
  try {
    ReadColmapModelBinary(dir / "m");
    FAIL();
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("images.bin: file ends"), std::string::npos) << e.what();
  }
  ColmapModel dangling = model;
  dangling.images.begin()->second.camera_id = 99;
  WriteColmapModelText(dangling, dir / "t");
  try {
    ReadColmapModelText(dir / "t");
    FAIL();
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("refers to camera 99"), std::string::npos) << e.what();
  }
  WriteColmapModelText(model, dir / "t2");
  WriteBytes(dir / "t2" / "cameras.txt", "1 PINHOLE 640 480 300 300 320\n");  // one param short
  EXPECT_THROW(ReadColmapModelText(dir / "t2"), DataError);
  WriteBytes(dir / "t2" / "cameras.txt", "1 WEIRD 640 480 300 300 320 240\n");
  EXPECT_THROW(ReadColmapModelText(dir / "t2"), DataError);
  WriteBytes(dir / "t2" / "cameras.txt", "1 PINHOLE 640 480 300 abc 320 240\n");
  EXPECT_THROW(ReadColmapModelText(dir / "t2"), DataError);
  WriteBytes(dir / "t2" / "cameras.txt", "1 PINHOLE -640 480 300 300 320 240\n");
  EXPECT_THROW(ReadColmapModelText(dir / "t2"), DataError);
}

// Regression (tests/bad_inputs): a trailing incomplete 2D point ("X Y") or track element
// (IMAGE_ID alone) used to end the list silently instead of failing.
TEST(ColmapBadInput, IncompleteTextPointsAndTracksAreRefused) {
  TempDir dir("colmap_incomplete");
  WriteBytes(dir / "cameras.txt", "1 PINHOLE 64 48 50 50 32 24\n");
  WriteBytes(dir / "points3D.txt", "");
  WriteBytes(dir / "images.txt", "1 1 0 0 0 0 0 3 1 view.png\n1.5 2.5 -1 4 5\n");
  try {
    ReadColmapModelText(dir.path());
    ADD_FAILURE() << "incomplete 2D point accepted";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("images.txt: line 2: incomplete 2D point"), std::string::npos) << e.what();
  }
  WriteBytes(dir / "images.txt", "1 1 0 0 0 0 0 3 1 view.png\n1.5 2.5 -1\n");
  EXPECT_EQ(ReadColmapModelText(dir.path()).images.at(1).points2D.size(), 1u);
  WriteBytes(dir / "points3D.txt", "1 0 0 0 255 0 0 0.5 1 0 1\n");
  try {
    ReadColmapModelText(dir.path());
    ADD_FAILURE() << "incomplete track accepted";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("points3D.txt: line 1: incomplete track"), std::string::npos) << e.what();
  }
  WriteBytes(dir / "points3D.txt", "1 0 0 0 255 0 0 0.5 1 0\n");
  EXPECT_EQ(ReadColmapModelText(dir.path()).points3D.at(1).track.size(), 1u);
}

// Regression (fuzz_colmap_bin): a count larger than the rest of the file can hold is refused
// before anything is allocated for it (it used to allocate 1.5 GB for 2^26 2D points).
TEST(ColmapBadInput, CountsBeyondTheFileAreRefusedBeforeAllocating) {
  TempDir dir("colmap_counts");
  WriteColmapModelBinary(SyntheticModel(), dir / "m");
  std::string images = ReadBytes(dir / "m" / "images.bin");
  // The first image's 2D point count sits right after its name's terminating zero.
  const auto name_end = images.find('\0', 8 + 4 + 56 + 4);
  ASSERT_NE(name_end, std::string::npos);
  const std::uint64_t huge = 1u << 25;
  images.replace(name_end + 1, 8, reinterpret_cast<const char*>(&huge), 8);
  WriteBytes(dir / "m" / "images.bin", images);
  try {
    ReadColmapModelBinary(dir / "m");
    ADD_FAILURE() << "accepted";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("images.bin: file ends: 2D point count 33554432 needs at least"),
              std::string::npos) << e.what();
  }
}

TEST(Camera, ModelsNamesAndDistortion) {
  EXPECT_EQ(CameraModelName(4).value(), "OPENCV");
  EXPECT_EQ(static_cast<int>(CameraModelFromName("FULL_OPENCV").value()), 6);
  EXPECT_FALSE(CameraModelName(42));
  Camera simple;
  simple.model = CameraModel::kSimpleRadial;
  simple.width = 100;
  simple.height = 80;
  simple.params = {90, 50, 40, 0.0};
  EXPECT_TRUE(simple.IsPinhole());
  EXPECT_EQ(simple.fy(), 90);
  EXPECT_EQ(simple.cy(), 40);
  simple.params[3] = 0.02;
  EXPECT_FALSE(simple.IsPinhole());
  EXPECT_EQ(simple.OpenCvDistortion().value(), (std::vector<double>{0.02, 0, 0, 0}));
  const Camera half = simple.PinholePart().Downscaled(2);
  EXPECT_EQ(half.width, 50);
  EXPECT_EQ(half.cx(), 25);
  EXPECT_EQ(half.fx(), 45);
  Camera fov = Camera::Pinhole(10, 10, 5, 5, 5, 5);
  fov.model = CameraModel::kFov;
  fov.params.push_back(0.3);
  EXPECT_FALSE(fov.OpenCvDistortion());
}

TEST(Camera, ImageSizeProblemRefusesWhatAnIntCannotHold) {
  EXPECT_EQ(ImageSizeProblem(64, 48), "");
  EXPECT_EQ(ImageSizeProblem(1, kMaxImageSide), "");
  EXPECT_NE(
      ImageSizeProblem(4294967360.0, 48).find("image size 4294967360x48 must be whole numbers in 1..1048576"),
      std::string::npos);  // 2^32 + 64: would narrow to 64
  EXPECT_NE(ImageSizeProblem(kMaxImageSide + 1.0, 48), "");
  EXPECT_NE(ImageSizeProblem(0, 48), "");
  EXPECT_NE(ImageSizeProblem(64, -48), "");
  EXPECT_NE(ImageSizeProblem(64.5, 48), "");
  EXPECT_NE(ImageSizeProblem(std::nan(""), 48), "");
  EXPECT_NE(ImageSizeProblem(64, std::numeric_limits<double>::infinity()), "");
}

}  // namespace
}  // namespace pugs::io
