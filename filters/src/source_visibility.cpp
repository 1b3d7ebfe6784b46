#include "pugs/filters/source_visibility.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <set>
#include <sstream>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"

namespace pugs::filters {

std::vector<std::size_t> PerViewCounts(const SourceVisibility& visibility) {
  std::vector<std::size_t> counts(visibility.views.size(), 0);
  for (const auto& views : visibility.views_of_point)
    for (const std::uint32_t v : views)
      if (v < counts.size()) ++counts[v];
  return counts;
}

std::string ValidateSourceVisibility(const SourceVisibility& visibility) {
  if (visibility.mode != kVisibilityModeRenderedDepth && visibility.mode != kVisibilityModeZBuffer)
    return "mode \"" + visibility.mode + "\" is not \"rendered-depth\" or \"zbuffer\"";
  if (!std::isfinite(visibility.tolerance_m) || visibility.tolerance_m < 0.0)
    return "tolerance_m must be finite and >= 0";
  std::set<std::string> names;
  for (const auto& name : visibility.views) {
    if (name.empty()) return "empty view name";
    if (!names.insert(name).second) return "view \"" + name + "\" is listed twice";
  }
  for (std::size_t i = 0; i < visibility.views_of_point.size(); ++i) {
    const auto& views = visibility.views_of_point[i];
    for (std::size_t k = 0; k < views.size(); ++k) {
      if (views[k] >= visibility.views.size())
        return "point " + std::to_string(i) + ": view index " + std::to_string(views[k]) + " out of range (" +
               std::to_string(visibility.views.size()) + " views)";
      if (k > 0 && views[k] <= views[k - 1])
        return "point " + std::to_string(i) + ": view indices not strictly increasing";
    }
  }
  return {};
}

SourceVisibility ReadSourceVisibility(const std::filesystem::path& path) {
  const std::string text = ReadTextFile(path);
  SourceVisibility visibility;
  try {
    const nlohmann::json root = nlohmann::json::parse(text);
    if (!root.is_object() || root.value("format", "") != kVisibilityFormat)
      throw std::runtime_error(std::string("not a ") + kVisibilityFormat + " file");
    // Each member's type is checked first, so an error names the member, not a json exception.
    auto require = [&](const char* key, bool (nlohmann::json::*is_kind)() const noexcept, const char* what) {
      if (!root.contains(key)) throw std::runtime_error(std::string("no \"") + key + "\" member");
      if (!(root[key].*is_kind)()) throw std::runtime_error(std::string("\"") + key + "\" must be " + what);
    };
    require("views", &nlohmann::json::is_array, "an array of view names");
    for (const auto& name : root["views"])
      if (!name.is_string()) throw std::runtime_error("\"views\" must be an array of view names");
    require("mode", &nlohmann::json::is_string, "a string");
    require("tolerance_m", &nlohmann::json::is_number, "a number");
    require("sources", &nlohmann::json::is_number_unsigned, "a count");
    require("visible", &nlohmann::json::is_array, "an array");
    visibility.views = root["views"].get<std::vector<std::string>>();
    visibility.mode = root["mode"].get<std::string>();
    visibility.tolerance_m = root["tolerance_m"].get<double>();
    const auto& visible = root["visible"];
    visibility.views_of_point.reserve(visible.size());
    for (const auto& entry : visible) {
      if (!entry.is_array()) throw std::runtime_error("\"visible\" entries must be arrays of view indices");
      std::vector<std::uint32_t> views;
      views.reserve(entry.size());
      for (const auto& v : entry) {
        if (!v.is_number_unsigned()) throw std::runtime_error("view indices must be non-negative integers");
        // Range-checked before the narrowing, which would wrap 2^32 to view 0.
        if (v.get<std::uint64_t>() >= visibility.views.size())
          throw std::runtime_error("point " + std::to_string(visibility.views_of_point.size()) +
                                   ": view index " + v.dump() + " out of range (" +
                                   std::to_string(visibility.views.size()) + " views)");
        views.push_back(static_cast<std::uint32_t>(v.get<std::uint64_t>()));
      }
      visibility.views_of_point.push_back(std::move(views));
    }
    const std::size_t sources = root["sources"].get<std::size_t>();
    if (sources != visibility.views_of_point.size())
      throw std::runtime_error("\"sources\" is " + std::to_string(sources) + " but \"visible\" has " +
                               std::to_string(visibility.views_of_point.size()) + " entries");
    const std::string problem = ValidateSourceVisibility(visibility);
    if (!problem.empty()) throw std::runtime_error(problem);
    if (root.contains("per_view_counts")) {
      const auto counts = root["per_view_counts"].get<std::vector<std::size_t>>();
      if (counts != PerViewCounts(visibility))
        throw std::runtime_error("\"per_view_counts\" disagrees with \"visible\"");
    }
  } catch (const DataError&) {
    throw;
  } catch (const std::exception& e) {
    throw DataError(path, e.what());
  }
  return visibility;
}

void WriteSourceVisibility(const std::filesystem::path& path, const SourceVisibility& visibility) {
  const std::string problem = ValidateSourceVisibility(visibility);
  if (!problem.empty()) throw DataError(path, "refusing to write an invalid visibility: " + problem);
  std::ostringstream out;
  out << "{\n  \"format\": " << nlohmann::json(kVisibilityFormat).dump() << ",\n";
  out << "  \"sources\": " << visibility.views_of_point.size() << ",\n";
  out << "  \"views\": " << nlohmann::json(visibility.views).dump() << ",\n";
  out << "  \"mode\": " << nlohmann::json(visibility.mode).dump() << ",\n";
  out << "  \"tolerance_m\": " << nlohmann::json(visibility.tolerance_m).dump() << ",\n";
  out << "  \"per_view_counts\": " << nlohmann::json(PerViewCounts(visibility)).dump() << ",\n";
  out << "  \"visible\": [";
  for (std::size_t i = 0; i < visibility.views_of_point.size(); ++i) {
    out << (i ? ",\n    " : "\n    ") << nlohmann::json(visibility.views_of_point[i]).dump();
  }
  out << (visibility.views_of_point.empty() ? "]\n}\n" : "\n  ]\n}\n");
  WriteTextAtomically(path, out.str());
}

}  // namespace pugs::filters
