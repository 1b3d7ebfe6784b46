// PCD I/O for GaussianPoint. This TU instantiates PCL's PCD templates (pcd_io.h includes its
// impl), so it is the only io TU that includes pcl/io.
#include <pcl/io/pcd_io.h>

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/io/gaussian_io.h"

namespace pugs::io {
namespace {

const char* TypeLetter(std::uint8_t datatype) {
  switch (datatype) {
    case pcl::PCLPointField::INT8:
    case pcl::PCLPointField::INT16:
    case pcl::PCLPointField::INT32:
      return "I";
    case pcl::PCLPointField::UINT8:
    case pcl::PCLPointField::UINT16:
    case pcl::PCLPointField::UINT32:
      return "U";
    default:
      return "F";
  }
}

std::string Describe(const pcl::PCLPointField& f) {
  std::ostringstream s;
  s << "TYPE " << TypeLetter(f.datatype) << " SIZE " << pcl::getFieldSize(f.datatype) << " COUNT "
    << f.count;
  return s.str();
}

// Checks the header against GaussianPoint and the body size against the file size, so that
// PCL never silently zeroes a field or reads past a truncated body.
void ValidatePcd(const std::filesystem::path& path) {
  std::error_code ec;
  const auto file_size = std::filesystem::file_size(path, ec);
  if (ec) throw DataError(path, "cannot open: " + ec.message());
  pcl::PCLPointCloud2 header;
  Eigen::Vector4f origin;
  Eigen::Quaternionf orientation;
  int version = 0, data_type = 0;
  unsigned int data_idx = 0;
  pcl::PCDReader reader;
  if (reader.readHeader(path.string(), header, origin, orientation, version, data_type, data_idx) < 0)
    throw DataError(path, "not a valid PCD file (unreadable or inconsistent header)");
  const std::uint64_t points = static_cast<std::uint64_t>(header.width) * header.height;

  std::vector<pcl::PCLPointField> expected;
  pcl::getFields<GaussianPoint>(expected);
  static const std::set<std::string> required = {"x", "y", "z", "f_dc", "opacity", "scale", "rot"};
  for (const auto& want : expected) {
    const pcl::PCLPointField* have = nullptr;
    for (const auto& f : header.fields)
      if (f.name == want.name) have = &f;
    if (!have) {
      if (required.count(want.name))
        throw DataError(path, "missing required field '" + want.name + "' (not a Gaussian PCD?)");
      continue;
    }
    if (have->datatype != want.datatype || have->count != want.count)
      throw DataError(path, "field '" + want.name + "' has " + Describe(*have) + ", expected " +
                                Describe(want));
  }

  std::uint64_t point_size = 0;
  for (const auto& f : header.fields) point_size += pcl::getFieldSize(f.datatype) * std::uint64_t(f.count);
  if (data_type == 1) {
    const std::uint64_t needed = data_idx + point_size * points;
    if (needed > file_size)
      throw DataError(path, "truncated binary body: header promises " + std::to_string(points) +
                                " points (" + std::to_string(needed) + " bytes), file has " +
                                std::to_string(file_size) + " bytes");
  } else if (data_type == 2) {
    std::ifstream in(path, std::ios::binary);
    in.seekg(data_idx);
    std::uint32_t sizes[2] = {0, 0};
    in.read(reinterpret_cast<char*>(sizes), sizeof(sizes));
    if (!in && points > 0) throw DataError(path, "truncated binary_compressed body (no size header)");
    if (points > 0 && data_idx + 8ull + sizes[0] > file_size)
      throw DataError(path, "truncated binary_compressed body: " + std::to_string(sizes[0]) +
                                " compressed bytes promised, " +
                                std::to_string(file_size - std::min<std::uint64_t>(file_size, data_idx + 8)) +
                                " present");
    if (points > 0 && sizes[1] != point_size * points)
      throw DataError(path, "binary_compressed body holds " + std::to_string(sizes[1]) +
                                " bytes, header promises " + std::to_string(point_size * points));
  } else {
    std::ifstream in(path, std::ios::binary);
    in.seekg(data_idx);
    std::uint64_t lines = 0;
    std::string line;
    while (lines < points && std::getline(in, line))
      if (line.find_first_not_of(" \t\r") != std::string::npos) ++lines;
    if (lines < points)
      throw DataError(path, "truncated ascii body: header promises " + std::to_string(points) +
                                " points, file has " + std::to_string(lines));
  }
}

}  // namespace

GaussianCloud LoadGaussianPcd(const std::filesystem::path& path) {
  ValidatePcd(path);
  GaussianCloud cloud;
  pcl::PCDReader reader;
  // Absent optional fields are expected (validated above); keep PCL from warning about each.
  const auto verbosity = pcl::console::getVerbosityLevel();
  pcl::console::setVerbosityLevel(pcl::console::L_ERROR);
  const int status = reader.read(path.string(), cloud);
  pcl::console::setVerbosityLevel(verbosity);
  if (status < 0) throw DataError(path, "PCL could not read the body");
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (!IsFinite(cloud[i]))
      throw DataError(path, "point " + std::to_string(i) +
                                " has a non-finite position, scale, rotation, opacity or colour");
  }
  return cloud;
}

void SaveGaussianPcd(const std::filesystem::path& path, const GaussianCloud& cloud,
                     PcdEncoding encoding) {
  if (cloud.empty()) throw DataError(path, "refusing to write an empty cloud");
  WriteFileAtomically(path, [&](const std::filesystem::path& tmp) {
    pcl::PCDWriter writer;
    int status = 0;
    switch (encoding) {
      case PcdEncoding::kAscii:
        status = writer.writeASCII(tmp.string(), cloud, 9);
        break;
      case PcdEncoding::kBinary:
        status = writer.writeBinary(tmp.string(), cloud);
        break;
      case PcdEncoding::kBinaryCompressed:
        status = writer.writeBinaryCompressed(tmp.string(), cloud);
        break;
    }
    if (status < 0) throw DataError(path, "PCL could not write the file (disk full?)");
  });
}

}  // namespace pugs::io
