// Internal to pugs::io: the PLY header parser and scalar decoding shared by the Gaussian
// reader (ply_io.cpp) and the mesh reader (mesh_io.cpp).
#pragma once

#include <algorithm>
#include <array>
#include <bit>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <istream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "pugs/core/error.h"

namespace pugs::io::internal {

enum class PlyFormat { kAscii, kBinaryLittle, kBinaryBig };


struct PlyProperty {
  std::string name;
  std::string type;        // scalar type, or the item type of a list
  std::string count_type;  // non-empty for list properties
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> properties;
};

inline int TypeSize(const std::string& type) {
  static const std::map<std::string, int> sizes = {
      {"char", 1},  {"uchar", 1},  {"int8", 1},    {"uint8", 1},   {"short", 2},  {"ushort", 2},
      {"int16", 2}, {"uint16", 2}, {"int", 4},     {"uint", 4},    {"int32", 4},  {"uint32", 4},
      {"float", 4}, {"float32", 4}, {"double", 8}, {"float64", 8}};
  const auto it = sizes.find(type);
  return it == sizes.end() ? 0 : it->second;
}

template <typename T>
T ReadRaw(const char* bytes, bool swap) {
  T value;
  std::array<char, sizeof(T)> buffer;
  std::memcpy(buffer.data(), bytes, sizeof(T));
  if (swap) std::reverse(buffer.begin(), buffer.end());
  std::memcpy(&value, buffer.data(), sizeof(T));
  return value;
}

inline double ReadBinaryScalar(const std::string& type, const char* bytes, bool swap) {
  if (type == "char" || type == "int8") return ReadRaw<std::int8_t>(bytes, swap);
  if (type == "uchar" || type == "uint8") return ReadRaw<std::uint8_t>(bytes, swap);
  if (type == "short" || type == "int16") return ReadRaw<std::int16_t>(bytes, swap);
  if (type == "ushort" || type == "uint16") return ReadRaw<std::uint16_t>(bytes, swap);
  if (type == "int" || type == "int32") return ReadRaw<std::int32_t>(bytes, swap);
  if (type == "uint" || type == "uint32") return ReadRaw<std::uint32_t>(bytes, swap);
  if (type == "float" || type == "float32") return ReadRaw<float>(bytes, swap);
  return ReadRaw<double>(bytes, swap);
}

struct PlyHeader {
  PlyFormat format = PlyFormat::kAscii;
  std::vector<PlyElement> elements;
};

inline PlyHeader ReadPlyHeader(std::istream& in, const std::filesystem::path& path) {
  std::string line;
  if (!std::getline(in, line) || (line != "ply" && line != "ply\r"))
    throw DataError(path, "not a PLY file (first line is not 'ply')");

  PlyHeader header;
  PlyFormat& format = header.format;
  bool have_format = false;
  std::vector<PlyElement>& elements = header.elements;
  int line_number = 1;
  while (true) {
    if (!std::getline(in, line)) throw DataError(path, "header has no end_header line");
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    if (keyword == "end_header") break;
    if (keyword == "comment" || keyword == "obj_info" || keyword.empty()) continue;
    if (keyword == "format") {
      std::string name, version;
      words >> name >> version;
      if (name == "ascii") format = PlyFormat::kAscii;
      else if (name == "binary_little_endian") format = PlyFormat::kBinaryLittle;
      else if (name == "binary_big_endian") format = PlyFormat::kBinaryBig;
      else throw DataError(path, "line " + std::to_string(line_number) + ": unknown format '" + name + "'");
      have_format = true;
    } else if (keyword == "element") {
      PlyElement element;
      long long count = -1;
      words >> element.name >> count;
      if (!words || count < 0)
        throw DataError(path, "line " + std::to_string(line_number) + ": bad element line '" + line + "'");
      element.count = static_cast<std::uint64_t>(count);
      elements.push_back(element);
    } else if (keyword == "property") {
      if (elements.empty())
        throw DataError(path, "line " + std::to_string(line_number) + ": property before any element");
      PlyProperty property;
      std::string type;
      words >> type;
      if (type == "list") {
        words >> property.count_type >> property.type >> property.name;
        if (!TypeSize(property.count_type) || !TypeSize(property.type))
          throw DataError(path, "line " + std::to_string(line_number) + ": bad list property");
      } else {
        property.type = type;
        words >> property.name;
        if (!TypeSize(type))
          throw DataError(path, "line " + std::to_string(line_number) + ": unknown type '" + type + "'");
      }
      if (property.name.empty())
        throw DataError(path, "line " + std::to_string(line_number) + ": property without a name");
      elements.back().properties.push_back(property);
    } else {
      throw DataError(path, "line " + std::to_string(line_number) + ": unknown header keyword '" + keyword + "'");
    }
  }
  if (!have_format) throw DataError(path, "header has no format line");
  return header;
}

/// \brief True if binary values must be byte-swapped on this machine.
inline bool NeedsSwap(PlyFormat format) {
  return (format == PlyFormat::kBinaryBig) == (std::endian::native == std::endian::little);
}

/// \brief Reads one row of `element` (each property as doubles; a list gives its items).
/// `values` may be null to skip the row. Throws DataError when the file ends.
inline void ReadPlyRow(std::istream& in, const PlyElement& element, PlyFormat format,
                       std::vector<std::vector<double>>* values, const std::filesystem::path& path) {
  if (values) values->assign(element.properties.size(), {});
  if (format == PlyFormat::kAscii) {
    std::string line;
    if (!std::getline(in, line)) throw DataError(path, "file ends inside element '" + element.name + "'");
    if (!values) return;
    std::istringstream words(line);
    for (std::size_t i = 0; i < element.properties.size(); ++i) {
      const PlyProperty& p = element.properties[i];
      double v = 0;
      std::size_t count = 1;
      if (!p.count_type.empty()) {
        if (!(words >> v) || v < 0) throw DataError(path, "element '" + element.name + "': bad list count");
        count = static_cast<std::size_t>(v);
      }
      for (std::size_t k = 0; k < count; ++k) {
        if (!(words >> v))
          throw DataError(path, "element '" + element.name + "': property '" + p.name + "' is not a number");
        (*values)[i].push_back(v);
      }
    }
    return;
  }
  const bool swap = NeedsSwap(format);
  char buffer[8];
  for (std::size_t i = 0; i < element.properties.size(); ++i) {
    const PlyProperty& p = element.properties[i];
    std::size_t count = 1;
    if (!p.count_type.empty()) {
      in.read(buffer, TypeSize(p.count_type));
      count = static_cast<std::size_t>(ReadBinaryScalar(p.count_type, buffer, swap));
    }
    for (std::size_t k = 0; k < count && in; ++k) {
      in.read(buffer, TypeSize(p.type));
      if (values) (*values)[i].push_back(ReadBinaryScalar(p.type, buffer, swap));
    }
    if (!in) throw DataError(path, "file ends inside element '" + element.name + "'");
  }
}

/// \brief Skips the `element.count` rows of an element we do not read. A binary element without
/// properties has no bytes, so it is skipped at once: looping over its (untrusted, up to 2^64)
/// rows would read nothing and never end (fuzz_ply, fuzz/regressions/ply_empty_element_rows.ply).
inline void SkipPlyElement(std::istream& in, const PlyElement& element, PlyFormat format,
                           const std::filesystem::path& path) {
  if (format != PlyFormat::kAscii && element.properties.empty()) return;
  for (std::uint64_t i = 0; i < element.count; ++i) ReadPlyRow(in, element, format, nullptr, path);
}

}  // namespace pugs::io::internal
