#include "pugs/io/colmap.h"

#include <fstream>
#include <sstream>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"

namespace pugs::io {
namespace {

// Little-endian binary reader that names the file and record on truncation.
class BinaryReader {
 public:
  explicit BinaryReader(const std::filesystem::path& path) : path_(path), in_(path, std::ios::binary) {
    if (!in_) throw DataError(path, "cannot open for reading");
    std::error_code ec;
    size_ = std::filesystem::file_size(path, ec);
  }
  template <typename T>
  T Read(const char* what) {
    T value{};
    if (!in_.read(reinterpret_cast<char*>(&value), sizeof(T)))
      throw DataError(path_, std::string("file ends while reading ") + what + Where());
    return value;
  }
  std::string ReadName() {
    std::string name;
    char c;
    while (in_.get(c) && c != '\0') {
      name.push_back(c);
      if (name.size() > 4096) throw DataError(path_, "image name longer than 4096 bytes" + Where());
    }
    if (!in_) throw DataError(path_, "file ends inside an image name" + Where());
    return name;
  }
  // A count of records taking at least `min_bytes_each` bytes: refused when the rest of the file
  // cannot hold them, before anything is allocated for them (found by fuzz_colmap_bin: a
  // 100-byte images.bin announcing 2^26 2D points made the reader allocate 1.5 GB).
  std::uint64_t ReadCount(const char* what, std::uint64_t max_plausible, std::uint64_t min_bytes_each) {
    const auto count = Read<std::uint64_t>(what);
    if (count > max_plausible)
      throw DataError(path_, std::string("implausible ") + what + " " + std::to_string(count) + Where());
    const auto at = in_.tellg();
    const std::uint64_t left = at < 0 || static_cast<std::uint64_t>(at) > size_ ? 0 : size_ - static_cast<std::uint64_t>(at);
    if (count > left / min_bytes_each)
      throw DataError(path_, std::string("file ends: ") + what + " " + std::to_string(count) + " needs at least " +
                                 std::to_string(count * min_bytes_each) + " bytes, " + std::to_string(left) +
                                 " left" + Where());
    return count;
  }
  void SetRecord(std::uint64_t record) { record_ = record; }
  bool AtEnd() { return in_.peek() == std::char_traits<char>::eof(); }

 private:
  std::string Where() const { return " (record " + std::to_string(record_) + ")"; }
  std::filesystem::path path_;
  std::ifstream in_;
  std::uint64_t record_ = 0;
  std::uint64_t size_ = 0;
};

class BinaryWriter {
 public:
  explicit BinaryWriter(std::ostream& out) : out_(out) {}
  template <typename T>
  void Write(const T& value) {
    out_.write(reinterpret_cast<const char*>(&value), sizeof(T));
  }
  void WriteName(const std::string& name) { out_.write(name.c_str(), static_cast<std::streamsize>(name.size() + 1)); }

 private:
  std::ostream& out_;
};

void CheckModel(const ColmapModel& model, const std::filesystem::path& images_file) {
  for (const auto& [id, image] : model.images) {
    if (!model.cameras.count(image.camera_id))
      throw DataError(images_file, "image " + std::to_string(id) + " ('" + image.name +
                                       "') refers to camera " + std::to_string(image.camera_id) +
                                       ", which cameras does not define");
    if (image.name.empty()) throw DataError(images_file, "image " + std::to_string(id) + " has no name");
  }
}

void SetPose(const double q[4], const double t[3], const std::filesystem::path& path, ColmapImage* image) {
  image->cam_from_world_qvec = Eigen::Vector4d(q[0], q[1], q[2], q[3]);
  image->cam_from_world_tvec = Eigen::Vector3d(t[0], t[1], t[2]);
  if (!(image->cam_from_world_qvec.norm() > 1e-12) || !image->cam_from_world_qvec.allFinite() ||
      !image->cam_from_world_tvec.allFinite())
    throw DataError(path, "image " + std::to_string(image->image_id) + " has an invalid pose");
}

std::string WithoutComment(std::string line) {
  if (!line.empty() && line.back() == '\r') line.pop_back();
  const auto first = line.find_first_not_of(" \t");
  if (first == std::string::npos || line[first] == '#') return {};
  return line.substr(first);
}

std::string TextLineError(int line_number, const std::string& what) {
  return "line " + std::to_string(line_number) + ": " + what;
}

}  // namespace

ColmapModel ReadColmapModelBinary(const std::filesystem::path& folder) {
  ColmapModel model;
  {
    const auto path = folder / "cameras.bin";
    BinaryReader in(path);
    const auto count = in.ReadCount("camera count", 1u << 24, 24);
    for (std::uint64_t i = 0; i < count; ++i) {
      in.SetRecord(i);
      Camera camera;
      camera.camera_id = in.Read<std::uint32_t>("camera_id");
      const int model_id = in.Read<std::int32_t>("model_id");
      const auto name = CameraModelName(model_id);
      if (!name) throw DataError(path, "camera " + std::to_string(camera.camera_id) + ": unknown model id " + std::to_string(model_id));
      camera.model = static_cast<CameraModel>(model_id);
      const std::uint64_t width = in.Read<std::uint64_t>("width"), height = in.Read<std::uint64_t>("height");
      if (const std::string problem =
              ImageSizeProblem(static_cast<double>(width), static_cast<double>(height));
          !problem.empty())
        throw DataError(path, "camera " + std::to_string(camera.camera_id) + ": " + problem);
      camera.width = static_cast<int>(width);
      camera.height = static_cast<int>(height);
      camera.params.resize(CameraModelParamCount(camera.model));
      for (double& p : camera.params) p = in.Read<double>("camera params");
      if (const std::string problem = camera.Validate(); !problem.empty()) throw DataError(path, problem);
      model.cameras[camera.camera_id] = camera;
    }
  }
  {
    const auto path = folder / "images.bin";
    BinaryReader in(path);
    const auto count = in.ReadCount("image count", 1u << 24, 73);
    for (std::uint64_t i = 0; i < count; ++i) {
      in.SetRecord(i);
      ColmapImage image;
      image.image_id = in.Read<std::uint32_t>("image_id");
      double q[4], t[3];
      for (double& v : q) v = in.Read<double>("qvec");
      for (double& v : t) v = in.Read<double>("tvec");
      SetPose(q, t, path, &image);
      image.camera_id = in.Read<std::uint32_t>("camera_id");
      image.name = in.ReadName();
      const auto n2d = in.ReadCount("2D point count", 1u << 26, 24);
      image.points2D.resize(n2d);
      image.point3D_ids.resize(n2d);
      for (std::uint64_t k = 0; k < n2d; ++k) {
        image.points2D[k].x() = in.Read<double>("2D point");
        image.points2D[k].y() = in.Read<double>("2D point");
        image.point3D_ids[k] = in.Read<std::uint64_t>("point3D_id");
      }
      model.images[image.image_id] = std::move(image);
    }
    CheckModel(model, path);
  }
  {
    const auto path = folder / "points3D.bin";
    if (std::filesystem::exists(path)) {
      BinaryReader in(path);
      const auto count = in.ReadCount("point count", 1u << 28, 51);
      for (std::uint64_t i = 0; i < count; ++i) {
        in.SetRecord(i);
        ColmapPoint3D point;
        point.point3D_id = in.Read<std::uint64_t>("point3D_id");
        for (int k = 0; k < 3; ++k) point.xyz[k] = in.Read<double>("xyz");
        for (auto& c : point.rgb) c = in.Read<std::uint8_t>("rgb");
        point.error = in.Read<double>("error");
        const auto track_length = in.ReadCount("track length", 1u << 20, 8);
        point.track.resize(track_length);
        for (auto& element : point.track) {
          element.image_id = in.Read<std::uint32_t>("track image_id");
          element.point2D_idx = in.Read<std::uint32_t>("track point2D_idx");
        }
        model.points3D[point.point3D_id] = std::move(point);
      }
    }
  }
  return model;
}

ColmapModel ReadColmapModelText(const std::filesystem::path& folder) {
  ColmapModel model;
  std::string raw;
  {
    const auto path = folder / "cameras.txt";
    std::ifstream in(path);
    if (!in) throw DataError(path, "cannot open for reading");
    int line_number = 0;
    while (std::getline(in, raw)) {
      ++line_number;
      const std::string line = WithoutComment(raw);
      if (line.empty()) continue;
      std::istringstream words(line);
      Camera camera;
      std::string model_name;
      long long width = 0, height = 0;
      if (!(words >> camera.camera_id >> model_name >> width >> height))
        throw DataError(path, TextLineError(line_number, "expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]"));
      const auto model_id = CameraModelFromName(model_name);
      if (!model_id) throw DataError(path, TextLineError(line_number, "unknown camera model '" + model_name + "'"));
      camera.model = *model_id;
      if (const std::string problem =
              ImageSizeProblem(static_cast<double>(width), static_cast<double>(height));
          !problem.empty())
        throw DataError(
            path, TextLineError(line_number, "camera " + std::to_string(camera.camera_id) + ": " + problem));
      camera.width = static_cast<int>(width);
      camera.height = static_cast<int>(height);
      double p;
      while (words >> p) camera.params.push_back(p);
      if (!words.eof()) throw DataError(path, TextLineError(line_number, "camera parameter is not a number"));
      if (const std::string problem = camera.Validate(); !problem.empty())
        throw DataError(path, TextLineError(line_number, problem));
      model.cameras[camera.camera_id] = camera;
    }
  }
  {
    const auto path = folder / "images.txt";
    std::ifstream in(path);
    if (!in) throw DataError(path, "cannot open for reading");
    int line_number = 0;
    while (std::getline(in, raw)) {
      ++line_number;
      const std::string line = WithoutComment(raw);
      if (line.empty()) continue;
      std::istringstream words(line);
      ColmapImage image;
      double q[4], t[3];
      if (!(words >> image.image_id >> q[0] >> q[1] >> q[2] >> q[3] >> t[0] >> t[1] >> t[2] >> image.camera_id))
        throw DataError(path, TextLineError(line_number, "expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME"));
      std::getline(words >> std::ws, image.name);
      while (!image.name.empty() && (image.name.back() == ' ' || image.name.back() == '\r')) image.name.pop_back();
      SetPose(q, t, path, &image);
      // The next line lists the 2D points (possibly empty).
      std::string points_line;
      if (std::getline(in, points_line)) ++line_number;
      if (!points_line.empty() && points_line.back() == '\r') points_line.pop_back();
      std::istringstream points(points_line);
      double x, y;
      long long id;
      // `points >> x >> y >> id` as a loop condition would take a trailing "X Y" for the end.
      while (points >> x) {
        if (!(points >> y >> id))
          throw DataError(path, TextLineError(line_number, "incomplete 2D point (expected X Y POINT3D_ID triples)"));
        image.points2D.emplace_back(x, y);
        image.point3D_ids.push_back(id < 0 ? kInvalidPoint3DId : static_cast<std::uint64_t>(id));
      }
      if (!points.eof()) throw DataError(path, TextLineError(line_number, "malformed 2D point list"));
      model.images[image.image_id] = std::move(image);
    }
    CheckModel(model, path);
  }
  {
    const auto path = folder / "points3D.txt";
    std::ifstream in(path);
    int line_number = 0;
    while (in && std::getline(in, raw)) {
      ++line_number;
      const std::string line = WithoutComment(raw);
      if (line.empty()) continue;
      std::istringstream words(line);
      ColmapPoint3D point;
      int rgb[3];
      if (!(words >> point.point3D_id >> point.xyz[0] >> point.xyz[1] >> point.xyz[2] >> rgb[0] >> rgb[1] >> rgb[2] >> point.error))
        throw DataError(path, TextLineError(line_number, "expected POINT3D_ID X Y Z R G B ERROR TRACK[]"));
      for (int k = 0; k < 3; ++k) {
        if (rgb[k] < 0 || rgb[k] > 255) throw DataError(path, TextLineError(line_number, "colour outside 0-255"));
        point.rgb[k] = static_cast<std::uint8_t>(rgb[k]);
      }
      ColmapTrackElement element;
      while (words >> element.image_id) {
        if (!(words >> element.point2D_idx))
          throw DataError(path, TextLineError(line_number, "incomplete track (expected IMAGE_ID POINT2D_IDX pairs)"));
        point.track.push_back(element);
      }
      if (!words.eof()) throw DataError(path, TextLineError(line_number, "malformed track"));
      model.points3D[point.point3D_id] = std::move(point);
    }
  }
  return model;
}

ColmapModel ReadColmapModel(const std::filesystem::path& folder) {
  if (std::filesystem::exists(folder / "cameras.bin") && std::filesystem::exists(folder / "images.bin"))
    return ReadColmapModelBinary(folder);
  if (std::filesystem::exists(folder / "cameras.txt") && std::filesystem::exists(folder / "images.txt"))
    return ReadColmapModelText(folder);
  throw DataError(folder, "no COLMAP model here (needs cameras and images as .bin or .txt)");
}

namespace {

// The files of a model folder; the folder is written as a whole (WriteFolderAtomically), so
// after a kill it holds the previous model or the new one, never files of both. A model of the
// other encoding is replaced too (the reader prefers .bin: a leftover would shadow the new one);
// other files in the folder are carried over.
bool IsColmapModelFile(const std::string& name) {
  for (const char* stem : {"cameras", "images", "points3D"})
    for (const char* ext : {".bin", ".txt"})
      if (name == std::string(stem) + ext) return true;
  return false;
}

// Writes `folder / name`'s content into the staging folder; errors name the final path.
void WriteModelFile(const std::filesystem::path& staging, const std::filesystem::path& folder,
                    const char* name, const std::function<void(std::ostream&)>& body) {
  const std::filesystem::path path = folder / name;
  std::ofstream out(staging / name, std::ios::binary);
  if (!out) throw DataError(path, "cannot write");
  body(out);
  out.flush();
  if (!out) throw DataError(path, "write failed (disk full?)");
}

}  // namespace

void WriteColmapModelBinary(const ColmapModel& model, const std::filesystem::path& folder) {
  WriteFolderAtomically(folder, [&](const std::filesystem::path& staging) {
  auto write = [&](const char* name, const std::function<void(BinaryWriter&)>& body) {
    WriteModelFile(staging, folder, name, [&](std::ostream& out) {
      BinaryWriter writer(out);
      body(writer);
    });
  };
  write("cameras.bin", [&](BinaryWriter& w) {
    w.Write<std::uint64_t>(model.cameras.size());
    for (const auto& [id, camera] : model.cameras) {
      w.Write<std::uint32_t>(id);
      w.Write<std::int32_t>(static_cast<int>(camera.model));
      w.Write<std::uint64_t>(camera.width);
      w.Write<std::uint64_t>(camera.height);
      for (double p : camera.params) w.Write<double>(p);
    }
  });
  write("images.bin", [&](BinaryWriter& w) {
    w.Write<std::uint64_t>(model.images.size());
    for (const auto& [id, image] : model.images) {
      const Eigen::Vector4d& q = image.cam_from_world_qvec;
      const Eigen::Vector3d& t = image.cam_from_world_tvec;
      w.Write<std::uint32_t>(id);
      for (int k = 0; k < 4; ++k) w.Write<double>(q[k]);
      for (int k = 0; k < 3; ++k) w.Write<double>(t[k]);
      w.Write<std::uint32_t>(image.camera_id);
      w.WriteName(image.name);
      w.Write<std::uint64_t>(image.points2D.size());
      for (std::size_t k = 0; k < image.points2D.size(); ++k) {
        w.Write<double>(image.points2D[k].x());
        w.Write<double>(image.points2D[k].y());
        w.Write<std::uint64_t>(image.point3D_ids[k]);
      }
    }
  });
  write("points3D.bin", [&](BinaryWriter& w) {
    w.Write<std::uint64_t>(model.points3D.size());
    for (const auto& [id, point] : model.points3D) {
      w.Write<std::uint64_t>(id);
      for (int k = 0; k < 3; ++k) w.Write<double>(point.xyz[k]);
      for (auto c : point.rgb) w.Write<std::uint8_t>(c);
      w.Write<double>(point.error);
      w.Write<std::uint64_t>(point.track.size());
      for (const auto& e : point.track) {
        w.Write<std::uint32_t>(e.image_id);
        w.Write<std::uint32_t>(e.point2D_idx);
      }
    }
  });
  }, IsColmapModelFile);
}

void WriteColmapModelText(const ColmapModel& model, const std::filesystem::path& folder) {
  auto format = [](double v) {
    std::ostringstream s;
    s.precision(17);  // doubles round-trip exactly
    s << v;
    return s.str();
  };
  std::ostringstream cameras;
  cameras << "# Camera list with one line of data per camera:\n"
          << "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
          << "# Number of cameras: " << model.cameras.size() << "\n";
  for (const auto& [id, camera] : model.cameras) {
    cameras << id << " " << *CameraModelName(static_cast<int>(camera.model)) << " " << camera.width << " "
            << camera.height;
    for (double p : camera.params) cameras << " " << format(p);
    cameras << "\n";
  }
  std::ostringstream images;
  images << "# Image list with two lines of data per image:\n"
         << "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
         << "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
         << "# Number of images: " << model.images.size() << "\n";
  for (const auto& [id, image] : model.images) {
    const Eigen::Vector4d& q = image.cam_from_world_qvec;
    const Eigen::Vector3d& t = image.cam_from_world_tvec;
    images << id;
    for (int k = 0; k < 4; ++k) images << " " << format(q[k]);
    for (int k = 0; k < 3; ++k) images << " " << format(t[k]);
    images << " " << image.camera_id << " " << image.name << "\n";
    for (std::size_t k = 0; k < image.points2D.size(); ++k) {
      if (k) images << " ";
      images << format(image.points2D[k].x()) << " " << format(image.points2D[k].y()) << " "
             << (image.point3D_ids[k] == kInvalidPoint3DId ? std::string("-1") : std::to_string(image.point3D_ids[k]));
    }
    images << "\n";
  }
  std::ostringstream points;
  points << "# 3D point list with one line of data per point:\n"
         << "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
         << "# Number of points: " << model.points3D.size() << "\n";
  for (const auto& [id, point] : model.points3D) {
    points << id << " " << format(point.xyz[0]) << " " << format(point.xyz[1]) << " " << format(point.xyz[2]) << " "
           << int(point.rgb[0]) << " " << int(point.rgb[1]) << " " << int(point.rgb[2]) << " " << format(point.error);
    for (const auto& e : point.track) points << " " << e.image_id << " " << e.point2D_idx;
    points << "\n";
  }
  WriteFolderAtomically(folder, [&](const std::filesystem::path& staging) {
    WriteModelFile(staging, folder, "cameras.txt", [&](std::ostream& out) { out << cameras.str(); });
    WriteModelFile(staging, folder, "images.txt", [&](std::ostream& out) { out << images.str(); });
    WriteModelFile(staging, folder, "points3D.txt", [&](std::ostream& out) { out << points.str(); });
  }, IsColmapModelFile);
}

std::filesystem::path FindColmapModelFolder(const std::filesystem::path& dir) {
  for (const auto& candidate : {dir, dir / "sparse" / "0", dir / "sparse", dir / "colmap" / "sparse" / "0"}) {
    if ((std::filesystem::exists(candidate / "cameras.bin") && std::filesystem::exists(candidate / "images.bin")) ||
        (std::filesystem::exists(candidate / "cameras.txt") && std::filesystem::exists(candidate / "images.txt")))
      return candidate;
  }
  return {};
}

}  // namespace pugs::io
