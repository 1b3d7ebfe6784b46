/// \file gaussian_io.h
/// \brief Reading and writing Gaussian clouds: PCD v0.7 (between stages), the de facto 3DGS
/// PLY (for viewers and other trainers) and antimatter15's `.splat` (web viewers).
/// Every loader validates before it trusts: a header that lies, a field whose COUNT or TYPE
/// differs from GaussianPoint's, a truncated body or a non-finite position is a DataError
/// naming the file. Every writer is atomic (temporary file, then rename).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "pugs/core/gaussian_point.h"

namespace pugs::io {

enum class PcdEncoding { kAscii, kBinary, kBinaryCompressed };

/// \brief Loads a GaussianPoint PCD. Required fields: x y z f_dc opacity scale rot; every
/// other GaussianPoint field is optional (missing ones keep GaussianPoint's defaults) but,
/// when present, must have exactly the type's TYPE, SIZE and COUNT (PCL itself would
/// silently zero it). Unknown fields are ignored.
GaussianCloud LoadGaussianPcd(const std::filesystem::path& path);

/// \brief Saves a GaussianPoint PCD (binary_compressed by default, as PCL's tools do).
/// ASCII is written with 9 significant digits, so it round-trips floats bit-exactly too.
void SaveGaussianPcd(const std::filesystem::path& path, const GaussianCloud& cloud,
                     PcdEncoding encoding = PcdEncoding::kBinaryCompressed);

struct PlyWriteOptions {
  /// SH degree to write (0-3); -1 writes the highest degree used by the cloud, so a
  /// degree-d PLY round-trips with exactly its 3((d+1)^2 - 1) f_rest properties.
  int sh_degree = -1;
  bool binary = true;           ///< binary_little_endian (else ascii).
  bool write_normals = true;    ///< nx ny nz, as INRIA writes them (zeros when unknown).
  std::string comment;          ///< Optional `comment` line (tool, version, iteration).
};

/// \brief Loads a 3DGS PLY (ascii, binary little or big endian). Properties are found by name;
/// the SH degree is inferred from the number of `f_rest_*` (0, 9, 24, 45); normals optional.
GaussianCloud LoadGaussianPly(const std::filesystem::path& path, int* sh_degree = nullptr);

/// \brief Names of the vertex properties in a PLY header, in file order (for describing files).
std::vector<std::string> PlyVertexProperties(const std::filesystem::path& path);

/// \brief Writes a 3DGS PLY in INRIA's property order, one vertex element, no faces/cameras.
void SaveGaussianPly(const std::filesystem::path& path, const GaussianCloud& cloud,
                     const PlyWriteOptions& options = {});

/// \brief Writes antimatter15's .splat (32 bytes per splat: float xyz, float linear scale,
/// RGBA8 with A = opacity, quaternion as uint8 q/|q|*128+128), sorted by decreasing
/// volume x opacity as the reference converter does. Lossy: no SH, 8-bit colour.
void SaveSplat(const std::filesystem::path& path, const GaussianCloud& cloud);

/// \brief Reads a .splat back (colour into f_dc, opacity and scale into storage form).
GaussianCloud LoadSplat(const std::filesystem::path& path);

/// \brief Loads a cloud by extension: .pcd, .ply or .splat.
GaussianCloud LoadGaussians(const std::filesystem::path& path);

/// \brief Saves a cloud by extension: .pcd (binary_compressed), .ply or .splat.
void SaveGaussians(const std::filesystem::path& path, const GaussianCloud& cloud);

}  // namespace pugs::io
