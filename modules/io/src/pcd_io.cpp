// PCD I/O for GaussianPoint. This TU instantiates PCL's PCD templates (pcd_io.h includes its
// impl), so it is the only io TU that includes pcl/io.
#include <pcl/io/pcd_io.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <vector>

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

// What the header promises, read before PCL sees the file: PCL's readHeader sizes its buffer
// from POINTS (a lying count is a huge allocation), takes an unknown DATA kind for ascii and
// reads a file without a DATA line as if its header were the body.
// Returns WIDTH x HEIGHT as the header's lines say.
std::uint64_t CheckPcdHeaderPromises(const std::filesystem::path& path, std::uint64_t file_size) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  std::uint64_t width = 1, height = 1, points = 0;
  bool have_points = false, have_width = false;
  std::set<std::string> seen;
  std::vector<std::string> fields, sizes, types, counts;
  auto count = [&](std::istringstream& words, const std::string& key) {
    std::string word;
    words >> word;
    if (word.empty() || word.find_first_not_of("0123456789") != std::string::npos || word.size() > 19)
      throw DataError(path, "not a valid PCD file (" + key + " '" + word.substr(0, 32) + "' is not a count)");
    return std::stoull(word);
  };
  auto rest = [](std::istringstream& words) {
    std::vector<std::string> out;
    for (std::string word; words >> word;) out.push_back(word);
    return out;
  };
  while (std::getline(in, line)) {
    std::istringstream words(line);
    std::string key;
    words >> key;
    static const std::set<std::string> once = {"VERSION", "FIELDS", "SIZE", "TYPE", "COUNT",
                                               "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS"};
    if (once.count(key) && !seen.insert(key).second)
      throw DataError(path, "not a valid PCD file (" + key + " given twice)");
    if (key == "WIDTH") width = count(words, key), have_width = true;
    else if (key == "HEIGHT") height = count(words, key);
    else if (key == "POINTS") points = count(words, key), have_points = true;
    else if (key == "FIELDS") fields = rest(words);
    else if (key == "SIZE") sizes = rest(words);
    else if (key == "TYPE") types = rest(words);
    else if (key == "COUNT") counts = rest(words);
    else if (key == "DATA") {
      std::string kind;
      words >> kind;
      if (kind != "ascii" && kind != "binary" && kind != "binary_compressed")
        throw DataError(path, "not a valid PCD file (unknown DATA '" + kind +
                                  "', expected ascii, binary or binary_compressed)");
      // Without WIDTH, PCL's reader sizes the cloud and its buffer differently and indexes
      // past the end (found by fuzz_pcd); a v0.7 header always has it.
      if (!have_width) throw DataError(path, "not a valid PCD file (no WIDTH line)");
      // Every point takes at least one byte (ascii, binary); LZF expands at most ~100-fold.
      const std::uint64_t limit = kind == "binary_compressed" ? file_size * 128 : file_size;
      const bool grid_fits = height == 0 || width <= limit / height;
      if (!grid_fits || (have_points && points > limit))
        throw DataError(path, "header promises " +
                                  (grid_fits ? std::to_string(points)
                                             : std::to_string(width) + " x " + std::to_string(height)) +
                                  " points, more than a " + std::to_string(file_size) +
                                  "-byte file can hold");
      if (have_points && points != width * height)
        throw DataError(path, "not a valid PCD file (WIDTH x HEIGHT = " + std::to_string(width * height) +
                                  " but POINTS " + std::to_string(points) + ")");
      points = width * height;
      // PCL's readHeader allocates POINTS x (sum of SIZE x COUNT) bytes before its body is
      // read (fuzz_pcd: a SIZE of 8e76 made one point 4 GB), so the point size and the body
      // it implies are checked here, from the header text alone.
      if (fields.empty()) throw DataError(path, "not a valid PCD file (no FIELDS line)");
      if (sizes.size() != fields.size() || types.size() != fields.size() ||
          (!counts.empty() && counts.size() != fields.size()))
        throw DataError(path, "not a valid PCD file (" + std::to_string(fields.size()) + " FIELDS but " +
                                  std::to_string(sizes.size()) + " SIZE, " + std::to_string(types.size()) +
                                  " TYPE and " + std::to_string(counts.size()) + " COUNT entries)");
      std::uint64_t point_size = 0, values = 0;
      for (std::size_t i = 0; i < fields.size(); ++i) {
        const std::string& size = sizes[i];
        const std::string& type = types[i];
        if (size != "1" && size != "2" && size != "4" && size != "8")
          throw DataError(path, "not a valid PCD file (SIZE '" + size.substr(0, 32) + "' of field '" +
                                    fields[i].substr(0, 32) + "' is not 1, 2, 4 or 8)");
        if (type != "F" && type != "I" && type != "U")
          throw DataError(path, "not a valid PCD file (TYPE '" + type.substr(0, 32) + "' of field '" +
                                    fields[i].substr(0, 32) + "' is not F, I or U)");
        std::uint64_t n = 1;
        if (!counts.empty()) {
          const std::string& c = counts[i];
          if (c.empty() || c.size() > 9 || c.find_first_not_of("0123456789") != std::string::npos)
            throw DataError(path, "not a valid PCD file (COUNT '" + c.substr(0, 32) + "' of field '" +
                                      fields[i].substr(0, 32) + "' is not a count below 10^9)");
          n = std::stoull(c);
        }
        point_size += n * std::stoull(size);
        values += n;
      }
      // PCL keeps the point size in 32 bits.
      if (point_size == 0 || point_size > (1ull << 31))
        throw DataError(path, "not a valid PCD file (a point of " + std::to_string(point_size) +
                                  " bytes: SIZE x COUNT must sum to 1 byte .. 2 GiB)");
      const std::uint64_t data_idx = static_cast<std::uint64_t>(std::max<std::streamoff>(0, in.tellg()));
      const std::uint64_t body = file_size - std::min(file_size, data_idx);
      if (kind == "binary") {
        if (points > body / point_size)
          throw DataError(path, "truncated binary body: header promises " + std::to_string(points) +
                                    " points of " + std::to_string(point_size) + " bytes, file has " +
                                    std::to_string(body) + " bytes of body");
      } else if (kind == "ascii") {
        // Every value is at least one character and a separator.
        if (points > 0 && values > body / points)
          throw DataError(path, "truncated ascii body: header promises " + std::to_string(points) +
                                    " points of " + std::to_string(values) + " values, file has " +
                                    std::to_string(body) + " bytes of body");
      } else if (points > 0) {  // binary_compressed: [compressed size][uncompressed size][LZF]
        std::uint32_t declared[2] = {0, 0};
        in.read(reinterpret_cast<char*>(declared), sizeof(declared));
        if (!in) throw DataError(path, "truncated binary_compressed body (no size header)");
        if (declared[0] > body - 8)
          throw DataError(path, "truncated binary_compressed body: " + std::to_string(declared[0]) +
                                    " compressed bytes promised, " + std::to_string(body - 8) + " present");
        if (points > std::numeric_limits<std::uint64_t>::max() / point_size ||
            declared[1] != points * point_size)
          throw DataError(path, "binary_compressed body holds " + std::to_string(declared[1]) +
                                    " bytes, header promises " + std::to_string(points) + " points of " +
                                    std::to_string(point_size) + " bytes");
        if (declared[1] > 128ull * declared[0] + 1024)
          throw DataError(path, "binary_compressed body: " + std::to_string(declared[0]) +
                                    " compressed bytes cannot hold " + std::to_string(declared[1]) +
                                    " bytes (LZF expands at most ~100-fold)");
      }
      return points;
    }
  }
  throw DataError(path, "not a valid PCD file (no DATA line)");
}

// Checks every ascii row: exactly `values` numbers (PCL would zero what is missing or not a
// number, and read only the first values of a long row).
void CheckPcdAsciiRows(const std::filesystem::path& path, std::uint64_t data_idx, std::uint64_t points,
                       std::uint64_t values) {
  std::ifstream in(path, std::ios::binary);
  in.seekg(static_cast<std::streamoff>(data_idx));
  std::uint64_t rows = 0;
  std::string line;
  while (rows < points && std::getline(in, line)) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream words(line);
    std::string word;
    std::uint64_t n = 0;
    while (words >> word) {
      ++n;
      char* end = nullptr;
      errno = 0;
      (void)std::strtod(word.c_str(), &end);
      if (end == word.c_str() || *end != '\0')
        throw DataError(path, "ascii point " + std::to_string(rows) + ": value " + std::to_string(n) +
                                  " '" + word.substr(0, 32) + "' is not a number");
    }
    if (n != values)
      throw DataError(path, "ascii point " + std::to_string(rows) + " has " + std::to_string(n) +
                                " values, the header's fields need " + std::to_string(values));
    ++rows;
  }
  if (rows < points)
    throw DataError(path, "truncated ascii body: header promises " + std::to_string(points) +
                              " points, file has " + std::to_string(rows));
}

// Checks the header against GaussianPoint and the body size against the file size, so that
// PCL never silently zeroes a field or reads past a truncated body.
// Returns the number of points (WIDTH x HEIGHT).
std::uint64_t ValidatePcd(const std::filesystem::path& path) {
  std::error_code ec;
  const auto file_size = std::filesystem::file_size(path, ec);
  if (ec) throw DataError(path, "cannot open: " + ec.message());
  const std::uint64_t promised = CheckPcdHeaderPromises(path, file_size);
  pcl::PCLPointCloud2 header;
  Eigen::Vector4f origin;
  Eigen::Quaternionf orientation;
  int version = 0, data_type = 0;
  unsigned int data_idx = 0;
  pcl::PCDReader reader;
  // PCL reports header problems on stderr itself; the DataError below is the one error line.
  const auto verbosity = pcl::console::getVerbosityLevel();
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);
  int status = -1;
  try {
    status = reader.readHeader(path.string(), header, origin, orientation, version, data_type, data_idx);
  } catch (const std::exception& e) {  // PCL indexes its own vectors with at() (fuzz_pcd)
    pcl::console::setVerbosityLevel(verbosity);
    throw DataError(path, std::string("not a valid PCD file (") + e.what() + ")");
  }
  pcl::console::setVerbosityLevel(verbosity);
  if (status < 0) throw DataError(path, "not a valid PCD file (unreadable or inconsistent header)");
  const std::uint64_t points = static_cast<std::uint64_t>(header.width) * header.height;
  // PCL parses some mangled headers differently from the lines we checked (fuzz_pcd: NUL bytes
  // inside FIELDS and a line without a keyword left PCL with an empty grid for POINTS 1).
  if (points != promised)
    throw DataError(path, "not a valid PCD file (PCL reads a grid of " + std::to_string(points) +
                              " points, the WIDTH/HEIGHT lines say " + std::to_string(promised) + ")");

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
    std::uint64_t values = 0;
    for (const auto& f : header.fields) values += f.count;
    CheckPcdAsciiRows(path, data_idx, points, values);
  }
  return points;
}

}  // namespace

GaussianCloud LoadGaussianPcd(const std::filesystem::path& path) {
  const std::uint64_t promised = ValidatePcd(path);
  GaussianCloud cloud;
  pcl::PCDReader reader;
  // Absent optional fields are expected (validated above); keep PCL from warning about each,
  // and from printing its own error line beside ours (errors are one line naming the file).
  const auto verbosity = pcl::console::getVerbosityLevel();
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);
  // PCDReader::read<PointT> in two steps, so that the body PCL read is checked against the
  // grid before fromPCLPointCloud2 indexes it (fuzz_pcd: repeated header lines left PCL with a
  // grid its buffer does not hold, and it indexed an empty cloud).
  pcl::PCLPointCloud2 blob;
  Eigen::Vector4f origin;
  Eigen::Quaternionf orientation;
  int version = 0;
  int status = -1;
  try {
    status = reader.read(path.string(), blob, origin, orientation, version);
  } catch (const std::exception& e) {
    pcl::console::setVerbosityLevel(verbosity);
    throw DataError(path, std::string("not a valid PCD file (") + e.what() + ")");
  }
  pcl::console::setVerbosityLevel(verbosity);
  if (status < 0) throw DataError(path, "PCL could not read the body (corrupt data)");
  const std::uint64_t grid = static_cast<std::uint64_t>(blob.width) * blob.height;
  if (blob.data.size() != grid * blob.point_step)
    throw DataError(path, "inconsistent header: PCL read " + std::to_string(blob.data.size()) +
                              " bytes of body for " + std::to_string(grid) + " points of " +
                              std::to_string(blob.point_step) + " bytes");
  if (grid != promised)
    throw DataError(path, "not a valid PCD file (PCL read a grid of " + std::to_string(grid) +
                              " points, the WIDTH/HEIGHT lines say " + std::to_string(promised) + ")");
  cloud.sensor_origin_ = origin;
  cloud.sensor_orientation_ = orientation;
  if (grid == 0) return cloud;  // fromPCLPointCloud2 would take &cloud[0] of an empty cloud
  pcl::fromPCLPointCloud2(blob, cloud);
  cloud.sensor_origin_ = origin;
  cloud.sensor_orientation_ = orientation;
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
    try {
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
    } catch (const std::exception& e) {  // PCL throws pcl::IOException when fallocate/mmap fail
      std::string what = e.what();
      while (!what.empty() && (what.front() == ':' || what.front() == ' ')) what.erase(0, 1);
      throw DataError(path, "PCL could not write the file (disk full?): " + what);
    }
    if (status < 0) throw DataError(path, "PCL could not write the file (disk full?)");
  });
}

}  // namespace pugs::io
