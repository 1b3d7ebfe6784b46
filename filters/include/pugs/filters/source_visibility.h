/// \file source_visibility.h
/// \brief Which views see each source point: the `visibility.json` ("pugs.visibility/1") that
/// `pugs_sources` writes next to `sources.pcd` and `pugs_clip` reads.
///
/// \code
///   {"format": "pugs.visibility/1", "sources": 2, "views": ["a.png", "b.png"],
///    "mode": "rendered-depth", "tolerance_m": 0.0123,
///    "per_view_counts": [2, 1],
///    "visible": [[0, 1], [0]]}
/// \endcode
/// `visible[i]` lists, in increasing order, the indices into `views` of the views in which
/// source point i (the i-th point of sources.pcd) is visible; `per_view_counts[v]` is the
/// number of points visible in view v (redundant, checked on read).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace pugs::filters {

inline constexpr const char* kVisibilityFormat = "pugs.visibility/1";
inline constexpr const char* kVisibilityModeRenderedDepth = "rendered-depth";
inline constexpr const char* kVisibilityModeZBuffer = "zbuffer";

/// \brief Per-view visibility of source points.
struct SourceVisibility {
  std::vector<std::string> views;                        ///< Image file names, scene order.
  std::vector<std::vector<std::uint32_t>> views_of_point;  ///< Per point: sorted view indices.
  std::string mode;                                      ///< "rendered-depth" or "zbuffer".
  double tolerance_m = 0.0;                              ///< Occlusion tolerance used, metres.
};

/// \brief Points visible in each view (size = views.size()).
std::vector<std::size_t> PerViewCounts(const SourceVisibility& visibility);

/// \brief Describes what is wrong ("point 3: view index 7 out of range (2 views)") or returns
/// an empty string: known mode, finite tolerance >= 0, unique non-empty view names, view
/// indices in range, strictly increasing per point.
std::string ValidateSourceVisibility(const SourceVisibility& visibility);

/// \brief Reads and validates a visibility.json; throws DataError naming the file.
SourceVisibility ReadSourceVisibility(const std::filesystem::path& path);

/// \brief Writes visibility.json atomically (one line per point). Throws DataError if the
/// visibility does not validate or the file cannot be written.
void WriteSourceVisibility(const std::filesystem::path& path, const SourceVisibility& visibility);

}  // namespace pugs::filters
