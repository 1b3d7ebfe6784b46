// The de facto 3DGS PLY (graphdeco-inria `gaussian_model.py`): one vertex element with float
// properties x y z [nx ny nz] f_dc_0..2 f_rest_0..N opacity scale_0..2 rot_0..3. Our own reader
// and writer, because PCL's PLYWriter adds face/camera elements and writes arrays as lists.
#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <sstream>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/io/gaussian_io.h"
#include "ply_common.h"

namespace pugs::io {
namespace {

using internal::PlyElement;
using internal::PlyFormat;
using internal::PlyHeader;
using internal::PlyProperty;
using internal::ReadBinaryScalar;
using internal::ReadPlyHeader;
using internal::ReadRaw;
using internal::TypeSize;

std::optional<int> SuffixIndex(const std::string& name, const std::string& prefix) {
  if (name.rfind(prefix, 0) != 0) return std::nullopt;
  int value = -1;
  const char* begin = name.data() + prefix.size();
  const char* end = name.data() + name.size();
  auto [ptr, ec] = std::from_chars(begin, end, value);
  if (ec != std::errc() || ptr != end || value < 0) return std::nullopt;
  return value;
}

struct VertexLayout {
  std::vector<std::function<void(GaussianPoint&, float)>> setters;  // per property (may be null)
  int rest_count = 0;
};

}  // namespace

GaussianCloud LoadGaussianPly(const std::filesystem::path& path, int* sh_degree_out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DataError(path, "cannot open for reading");
  std::string line;
  const PlyHeader header = ReadPlyHeader(in, path);
  const PlyFormat format = header.format;
  const std::vector<PlyElement>& elements = header.elements;

  const auto vertex_it = std::find_if(elements.begin(), elements.end(),
                                      [](const PlyElement& e) { return e.name == "vertex"; });
  if (vertex_it == elements.end()) throw DataError(path, "no 'vertex' element");
  for (const auto& e : elements) {
    if (e.name == "chunk")
      throw DataError(path, "compressed 3DGS PLY (chunk element) is not supported; decompress it first");
  }
  const PlyElement& vertex = *vertex_it;

  // Map properties by name.
  VertexLayout layout;
  std::map<std::string, bool> seen;
  for (const auto& property : vertex.properties) {
    if (!property.count_type.empty())
      throw DataError(path, "vertex property '" + property.name + "' is a list; a 3DGS PLY has scalars only");
    std::function<void(GaussianPoint&, float)> setter;
    const std::string& n = property.name;
    if (n == "x") setter = [](GaussianPoint& p, float v) { p.x = v; };
    else if (n == "y") setter = [](GaussianPoint& p, float v) { p.y = v; };
    else if (n == "z") setter = [](GaussianPoint& p, float v) { p.z = v; };
    else if (n == "nx") setter = [](GaussianPoint& p, float v) { p.normal_x = v; };
    else if (n == "ny") setter = [](GaussianPoint& p, float v) { p.normal_y = v; };
    else if (n == "nz") setter = [](GaussianPoint& p, float v) { p.normal_z = v; };
    else if (n == "opacity") setter = [](GaussianPoint& p, float v) { p.opacity = v; };
    else if (auto i = SuffixIndex(n, "f_dc_"); i && *i < 3) setter = [k = *i](GaussianPoint& p, float v) { p.f_dc[k] = v; };
    else if (auto i = SuffixIndex(n, "scale_"); i && *i < 3) setter = [k = *i](GaussianPoint& p, float v) { p.scale[k] = v; };
    else if (auto i = SuffixIndex(n, "rot_"); i && *i < 4) setter = [k = *i](GaussianPoint& p, float v) { p.rot[k] = v; };
    else if (auto i = SuffixIndex(n, "f_rest_"); i) {
      layout.rest_count = std::max(layout.rest_count, *i + 1);
      setter = nullptr;  // placed after the count (and hence the degree) is known
    }
    if (seen[n]) throw DataError(path, "vertex property '" + n + "' appears twice");
    seen[n] = true;
    layout.setters.push_back(setter);
  }
  for (const char* name : {"x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2", "opacity", "scale_0", "scale_1",
                           "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"}) {
    if (!seen[name]) throw DataError(path, std::string("missing vertex property '") + name + "' (not a 3DGS PLY?)");
  }
  int degree = 0;
  switch (layout.rest_count) {
    case 0: degree = 0; break;
    case 9: degree = 1; break;
    case 24: degree = 2; break;
    case 45: degree = 3; break;
    default:
      throw DataError(path, std::to_string(layout.rest_count) +
                                " f_rest properties; a 3DGS PLY has 0, 9, 24 or 45 (SH degree 0-3)");
  }
  for (int i = 0; i < layout.rest_count; ++i)
    if (!seen["f_rest_" + std::to_string(i)]) throw DataError(path, "missing f_rest_" + std::to_string(i));
  const int per_channel = (degree + 1) * (degree + 1) - 1;
  for (std::size_t i = 0; i < vertex.properties.size(); ++i) {
    if (auto r = SuffixIndex(vertex.properties[i].name, "f_rest_")) {
      // PLY f_rest is channel-major per degree: index = c * per_channel + (k - 1).
      const int channel = *r / per_channel, k = *r % per_channel;
      layout.setters[i] = [slot = channel * kShRestCoefficients + k](GaussianPoint& p, float v) {
        p.f_rest[slot] = v;
      };
    }
  }
  if (sh_degree_out) *sh_degree_out = degree;

  GaussianCloud cloud;
  if (vertex.count > (1ull << 31)) throw DataError(path, "implausible vertex count " + std::to_string(vertex.count));
  // The cloud is allocated before the body is read, so the declared count must fit the bytes
  // that follow the header (fuzz_ply: 4.4 million vertices declared in a 2 kB file): a binary
  // vertex takes its record size, an ASCII one at least a line of one character. Files that
  // only fall short by a few rows still get the exact error from the row loop below.
  {
    const std::streamoff body_start = in.tellg();
    const std::uintmax_t file_size = std::filesystem::file_size(path);
    const std::uintmax_t body_bytes = body_start >= 0 && std::uintmax_t(body_start) < file_size ? file_size - body_start : 0;
    std::uintmax_t min_vertex_bytes = 2;  // ASCII: "0\n"
    if (format != PlyFormat::kAscii) {
      min_vertex_bytes = 0;
      for (const auto& p : vertex.properties) min_vertex_bytes += TypeSize(p.type);
    }
    if (min_vertex_bytes > 0 && vertex.count > body_bytes / min_vertex_bytes)
      throw DataError(path, "file ends after " + std::to_string(body_bytes / min_vertex_bytes) + " of " +
                                std::to_string(vertex.count) + " vertices (the header declares " +
                                std::to_string(vertex.count) + ", only " + std::to_string(body_bytes) +
                                " bytes follow it)");
  }
  cloud.resize(vertex.count);
  const bool swap = internal::NeedsSwap(format);

  for (auto it = elements.begin(); it != vertex_it; ++it)
    internal::SkipPlyElement(in, *it, format, path);

  if (format == PlyFormat::kAscii) {
    for (std::uint64_t i = 0; i < vertex.count; ++i) {
      if (!std::getline(in, line))
        throw DataError(path, "file ends after " + std::to_string(i) + " of " + std::to_string(vertex.count) + " vertices");
      const char* cursor = line.data();
      const char* end = line.data() + line.size();
      for (std::size_t j = 0; j < vertex.properties.size(); ++j) {
        while (cursor < end && (*cursor == ' ' || *cursor == '\t')) ++cursor;
        float value = 0;
        auto [ptr, ec] = std::from_chars(cursor, end, value);
        if (ec != std::errc())
          throw DataError(path, "vertex " + std::to_string(i) + ": property '" + vertex.properties[j].name + "' is not a number");
        cursor = ptr;
        if (layout.setters[j]) layout.setters[j](cloud[i], value);
      }
    }
  } else {
    std::size_t record_size = 0;
    for (const auto& p : vertex.properties) record_size += TypeSize(p.type);
    std::vector<char> record(record_size);
    for (std::uint64_t i = 0; i < vertex.count; ++i) {
      if (!in.read(record.data(), static_cast<std::streamsize>(record_size)))
        throw DataError(path, "file ends after " + std::to_string(i) + " of " + std::to_string(vertex.count) + " vertices");
      std::size_t offset = 0;
      for (std::size_t j = 0; j < vertex.properties.size(); ++j) {
        const auto& p = vertex.properties[j];
        float value;
        if ((p.type == "float" || p.type == "float32")) {
          value = ReadRaw<float>(record.data() + offset, swap);  // exact: no double detour
        } else {
          value = static_cast<float>(ReadBinaryScalar(p.type, record.data() + offset, swap));
        }
        if (layout.setters[j]) layout.setters[j](cloud[i], value);
        offset += TypeSize(p.type);
      }
    }
  }
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (!IsFinite(cloud[i]))
      throw DataError(path, "vertex " + std::to_string(i) + " has a non-finite position, scale, rotation, opacity or colour");
  }
  return cloud;
}

void SaveGaussianPly(const std::filesystem::path& path, const GaussianCloud& cloud,
                     const PlyWriteOptions& options) {
  if (options.sh_degree < -1 || options.sh_degree > 3)
    throw OptionError("SH degree must be -1 (auto) or 0-3, got " + std::to_string(options.sh_degree));
  const int degree = options.sh_degree < 0 ? UsedShDegree(cloud) : options.sh_degree;
  const int per_channel = (degree + 1) * (degree + 1) - 1;

  std::vector<std::string> names = {"x", "y", "z"};
  if (options.write_normals) names.insert(names.end(), {"nx", "ny", "nz"});
  for (int i = 0; i < 3; ++i) names.push_back("f_dc_" + std::to_string(i));
  for (int i = 0; i < 3 * per_channel; ++i) names.push_back("f_rest_" + std::to_string(i));
  names.push_back("opacity");
  for (int i = 0; i < 3; ++i) names.push_back("scale_" + std::to_string(i));
  for (int i = 0; i < 4; ++i) names.push_back("rot_" + std::to_string(i));

  std::ostringstream header;
  header << "ply\nformat " << (options.binary ? "binary_little_endian" : "ascii") << " 1.0\n";
  if (!options.comment.empty()) header << "comment " << options.comment << "\n";
  header << "element vertex " << cloud.size() << "\n";
  for (const auto& n : names) header << "property float " << n << "\n";
  header << "end_header\n";

  WriteFileAtomically(path, [&](const std::filesystem::path& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw DataError(path, "cannot write");
    out << header.str();
    std::vector<float> values;
    values.reserve(names.size());
    char text[32];
    for (const auto& p : cloud) {
      values.clear();
      values.insert(values.end(), {p.x, p.y, p.z});
      if (options.write_normals) values.insert(values.end(), {p.normal_x, p.normal_y, p.normal_z});
      values.insert(values.end(), std::begin(p.f_dc), std::end(p.f_dc));
      for (int c = 0; c < 3; ++c)
        for (int k = 0; k < per_channel; ++k) values.push_back(p.f_rest[c * kShRestCoefficients + k]);
      values.push_back(p.opacity);
      values.insert(values.end(), std::begin(p.scale), std::end(p.scale));
      values.insert(values.end(), std::begin(p.rot), std::end(p.rot));
      if (options.binary) {
        if constexpr (std::endian::native != std::endian::little) {
          for (float& v : values) v = std::bit_cast<float>(__builtin_bswap32(std::bit_cast<std::uint32_t>(v)));
        }
        out.write(reinterpret_cast<const char*>(values.data()),
                  static_cast<std::streamsize>(values.size() * sizeof(float)));
      } else {
        for (std::size_t i = 0; i < values.size(); ++i) {
          // Shortest representation that reads back to the same float: bit-exact ascii.
          auto [end, ec] = std::to_chars(text, text + sizeof(text), values[i]);
          (void)ec;
          out.write(text, end - text);
          out.put(i + 1 == values.size() ? '\n' : ' ');
        }
      }
    }
    out.flush();
    if (!out) throw DataError(path, "write failed (disk full?)");
  });
}

std::vector<std::string> PlyVertexProperties(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DataError(path, "cannot open for reading");
  std::vector<std::string> names;
  for (const auto& element : ReadPlyHeader(in, path).elements)
    if (element.name == "vertex")
      for (const auto& property : element.properties) names.push_back(property.name);
  return names;
}

}  // namespace pugs::io
