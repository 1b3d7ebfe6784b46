#include <cmath>
#include <fstream>
#include <limits>

#include "ply_common.h"
#include "pugs/core/error.h"
#include "pugs/core/format.h"
#include "pugs/io/mesh.h"

namespace pugs::io {

TriangleMesh LoadTriangleMesh(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DataError(path, "cannot open for reading");
  const internal::PlyHeader header = internal::ReadPlyHeader(in, path);
  TriangleMesh mesh;
  std::vector<std::vector<double>> row;
  bool have_vertices = false, have_faces = false;
  for (const auto& element : header.elements) {
    auto index_of = [&](const std::string& name) {
      for (std::size_t i = 0; i < element.properties.size(); ++i)
        if (element.properties[i].name == name) return static_cast<int>(i);
      return -1;
    };
    if (element.name == "vertex") {
      const int x = index_of("x"), y = index_of("y"), z = index_of("z");
      if (x < 0 || y < 0 || z < 0) throw DataError(path, "vertex element lacks x, y or z");
      for (std::uint64_t i = 0; i < element.count; ++i) {
        internal::ReadPlyRow(in, element, header.format, &row, path);
        if (!std::isfinite(row[x].at(0)) || !std::isfinite(row[y].at(0)) || !std::isfinite(row[z].at(0)))
          throw DataError(path, "vertex " + std::to_string(i) + " has a non-finite position");
        mesh.vertices.emplace_back(row[x].at(0), row[y].at(0), row[z].at(0));
      }
      have_vertices = true;
    } else if (element.name == "face") {
      int indices = index_of("vertex_indices");
      if (indices < 0) indices = index_of("vertex_index");
      const int part = index_of("part_id");
      if (indices < 0) throw DataError(path, "face element lacks vertex_indices");
      for (std::uint64_t i = 0; i < element.count; ++i) {
        internal::ReadPlyRow(in, element, header.format, &row, path);
        const auto& face = row[indices];
        if (face.size() < 3) throw DataError(path, "face " + std::to_string(i) + " has fewer than 3 vertices");
        for (double v : face) {
          if (!(v >= 0 && v < static_cast<double>(mesh.vertices.size())))  // also NaN
            throw DataError(path, "face " + std::to_string(i) + " refers to vertex " + FormatNumber(v, 12) +
                                      " of " + std::to_string(mesh.vertices.size()));
          if (v != std::floor(v))
            throw DataError(path, "face " + std::to_string(i) +
                                      " has a vertex index that is not a whole number (" +
                                      FormatNumber(v, 12) + ")");
        }
        // Checked before the conversion to int (out of range it is undefined).
        const double part_id = part >= 0 ? row[part].at(0) : 0.0;
        if (!(std::abs(part_id) <= std::numeric_limits<int>::max()) || part_id != std::floor(part_id))
          throw DataError(path, "face " + std::to_string(i) +
                                    " has a part_id that is not a 32-bit integer (" +
                                    FormatNumber(part_id, 12) + ")");
        for (std::size_t k = 1; k + 1 < face.size(); ++k) {
          mesh.triangles.emplace_back(static_cast<int>(face[0]), static_cast<int>(face[k]), static_cast<int>(face[k + 1]));
          mesh.triangle_parts.push_back(static_cast<int>(part_id));
        }
      }
      have_faces = true;
    } else {
      internal::SkipPlyElement(in, element, header.format, path);
    }
  }
  if (!have_vertices || !have_faces) throw DataError(path, "not a mesh: needs vertex and face elements");
  return mesh;
}

double SignedVolume(const TriangleMesh& mesh, int part) {
  double six_volume = 0;
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    if (part >= 0 && mesh.triangle_parts[t] != part) continue;
    const auto& f = mesh.triangles[t];
    six_volume += mesh.vertices[f[0]].dot(mesh.vertices[f[1]].cross(mesh.vertices[f[2]]));
  }
  return six_volume / 6.0;
}

}  // namespace pugs::io
