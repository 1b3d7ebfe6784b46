#include "pugs/masks/mask_set.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <optional>
#include <set>
#include <stdexcept>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/parallel.h"

namespace pugs::masks {
namespace {

constexpr const char* kSetsFormat = "pugs.masks/1";
constexpr const char* kSetFormat = "pugs.mask_set/1";

// Typed access to a JSON field with errors that name the file and the field.
const nlohmann::json& Field(const nlohmann::json& object, const char* key, const std::filesystem::path& file,
                            const std::string& where) {
  if (!object.is_object() || !object.contains(key))
    throw DataError(file, where + "missing \"" + key + "\"");
  return object.at(key);
}
std::string StringField(const nlohmann::json& object, const char* key, const std::filesystem::path& file,
                        const std::string& where = "") {
  const auto& value = Field(object, key, file, where);
  if (!value.is_string()) throw DataError(file, where + "\"" + key + "\" must be a string");
  return value.get<std::string>();
}
int IntField(const nlohmann::json& object, const char* key, const std::filesystem::path& file,
             const std::string& where = "") {
  const auto value = IntegerInRange(Field(object, key, file, where), std::numeric_limits<int>::min(),
                                    std::numeric_limits<int>::max());
  if (!value) throw DataError(file, where + "\"" + key + "\" must be an integer (32-bit)");
  return static_cast<int>(*value);
}
double NumberField(const nlohmann::json& object, const char* key, const std::filesystem::path& file,
                   const std::string& where = "") {
  const auto& value = Field(object, key, file, where);
  if (!value.is_number()) throw DataError(file, where + "\"" + key + "\" must be a number");
  return value.get<double>();
}

nlohmann::json ParseJsonFile(const std::filesystem::path& file) {
  const std::string text = ReadTextFile(file);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {  // parse errors and numbers out of range
    throw DataError(file, std::string("not valid JSON: ") + e.what());
  }
}

// A file or folder name that stays inside its folder.
bool IsPlainName(const std::string& name) {
  return !name.empty() && name != "." && name != ".." && name.find('/') == std::string::npos &&
         name.find('\\') == std::string::npos;
}

std::string MaskFileName(std::size_t index) {
  char name[32];
  std::snprintf(name, sizeof(name), "%03zu.png", index);
  return name;
}

void ValidateMask(const Mask& mask, int width, int height, const std::string& what) {
  if (mask.pixels.empty() || mask.pixels.cols != width || mask.pixels.rows != height)
    throw std::invalid_argument(what + ": pixels are " + std::to_string(mask.pixels.cols) + "x" +
                                std::to_string(mask.pixels.rows) + ", the image is " + std::to_string(width) + "x" +
                                std::to_string(height));
  const int area = cv::countNonZero(mask.pixels);
  if (area != mask.area)
    throw std::invalid_argument(what + ": area " + std::to_string(mask.area) + " but " + std::to_string(area) +
                                " pixels are inside");
  if (cv::boundingRect(mask.pixels) != mask.bbox) throw std::invalid_argument(what + ": bbox does not match the pixels");
}

std::filesystem::path WithoutTrailingSlash(const std::filesystem::path& dir) {
  std::filesystem::path normal = dir.lexically_normal();
  if (normal.filename().empty()) normal = normal.parent_path();
  return normal;
}

// Throws std::invalid_argument for a set WriteMaskSets cannot write; `dirs` collects the folder
// names of the sets checked so far (two images with one stem would share a folder).
void CheckMaskSet(const MaskSet& set, std::set<std::string>* dirs) {
  const std::string name = MaskSetDirName(set.image);
  if (!IsPlainName(name)) throw std::invalid_argument("image \"" + set.image + "\" has no usable file stem");
  if (!dirs->insert(name).second)
    throw std::invalid_argument("two images share the stem \"" + name + "\" (mask folders would collide)");
  if (set.width <= 0 || set.height <= 0) throw std::invalid_argument(set.image + ": image size not set");
  for (std::size_t m = 0; m < set.masks.size(); ++m)
    ValidateMask(set.masks[m], set.width, set.height, set.image + " mask " + std::to_string(m));
}

// Decodes one mask PNG and checks it against its index entry (size, 0/255 values, area, box).
// Returns the error instead of throwing, for the parallel reader.
std::optional<DataError> ReadMaskPixels(const std::filesystem::path& png,
                                        const std::filesystem::path& set_file, const std::string& where,
                                        int width, int height, Mask* mask) {
  if (!std::filesystem::exists(png)) return DataError(png, "missing (listed in " + set_file.string() + ")");
  const cv::Mat pixels = cv::imread(png.string(), cv::IMREAD_UNCHANGED);
  if (pixels.empty()) return DataError(png, "cannot be decoded as an image");
  if (pixels.type() != CV_8UC1)
    return DataError(png, "must be 8-bit single-channel (got " + std::to_string(pixels.channels()) +
                              " channels, depth " + std::to_string(pixels.depth()) + ")");
  if (pixels.cols != width || pixels.rows != height)
    return DataError(png, "is " + std::to_string(pixels.cols) + "x" + std::to_string(pixels.rows) +
                              ", the image is " + std::to_string(width) + "x" + std::to_string(height));
  const int inside = cv::countNonZero(pixels == 255);
  if (inside != cv::countNonZero(pixels)) return DataError(png, "values other than 0 and 255");
  if (inside != mask->area)
    return DataError(set_file, where + "area " + std::to_string(mask->area) + " but " +
                                   png.filename().string() + " has " + std::to_string(inside) +
                                   " inside pixels");
  if (cv::boundingRect(pixels) != mask->bbox)
    return DataError(set_file, where + "bbox does not match the pixels of " + png.filename().string());
  mask->pixels = pixels;
  return std::nullopt;
}

}  // namespace

std::optional<long long> IntegerInRange(const nlohmann::json& value, long long lo, long long hi) {
  if (value.is_number_unsigned()) {
    const std::uint64_t u = value.get<std::uint64_t>();
    if (hi < 0 || u > static_cast<std::uint64_t>(hi) || static_cast<long long>(u) < lo) return std::nullopt;
    return static_cast<long long>(u);
  }
  if (!value.is_number_integer()) return std::nullopt;
  const long long v = value.get<long long>();
  if (v < lo || v > hi) return std::nullopt;
  return v;
}

Mask MakeMask(const cv::Mat& pixels, float predicted_iou, float stability_score, int level) {
  if (pixels.channels() != 1) throw std::invalid_argument("MakeMask: pixels must have one channel");
  Mask mask;
  cv::Mat inside = pixels != 0;  // CV_8U, 255 / 0
  mask.pixels = inside;
  mask.area = cv::countNonZero(mask.pixels);
  mask.bbox = cv::boundingRect(mask.pixels);
  mask.predicted_iou = predicted_iou;
  mask.stability_score = stability_score;
  mask.level = level;
  return mask;
}

std::string MaskSetDirName(const std::string& image) {
  return std::filesystem::path(image).filename().stem().string();
}

std::vector<MaskSet> ReadMaskSets(const std::filesystem::path& dir) {
  std::vector<MaskSet> sets;
  ReadMaskSets(dir, [&](MaskSet&& set) { sets.push_back(std::move(set)); });
  return sets;
}

void ReadMaskSets(const std::filesystem::path& dir, const std::function<void(MaskSet&&)>& take) {
  const std::filesystem::path index_file = dir / "masks.json";
  if (!std::filesystem::is_directory(dir)) throw DataError(dir, "not a mask folder (no such folder)");
  if (!std::filesystem::exists(index_file)) throw DataError(index_file, "missing: not a pugs_masks output folder");
  const nlohmann::json index = ParseJsonFile(index_file);
  if (!index.is_object()) throw DataError(index_file, "must hold a JSON object");
  const std::string format = StringField(index, "format", index_file);
  if (format != kSetsFormat)
    throw DataError(index_file, "format is \"" + format + "\", expected \"" + kSetsFormat + "\"");
  StringField(index, "provider", index_file);
  const auto& images = Field(index, "images", index_file, "");
  if (!images.is_array()) throw DataError(index_file, "\"images\" must be an array");
  if (images.empty()) throw DataError(index_file, "lists no images");

  std::set<std::string> dirs;
  for (std::size_t i = 0; i < images.size(); ++i) {
    const std::string where = "images[" + std::to_string(i) + "]: ";
    const std::string image = StringField(images[i], "image", index_file, where);
    const std::string set_dir = StringField(images[i], "dir", index_file, where);
    const long long count = IntField(images[i], "masks", index_file, where);
    if (!IsPlainName(set_dir)) throw DataError(index_file, where + "\"dir\" must be a plain folder name");
    if (!dirs.insert(set_dir).second) throw DataError(index_file, where + "folder \"" + set_dir + "\" listed twice");
    if (count < 0) throw DataError(index_file, where + "\"masks\" must be >= 0");

    const std::filesystem::path set_file = dir / set_dir / "index.json";
    if (!std::filesystem::exists(set_file)) throw DataError(set_file, "missing (listed in " + index_file.string() + ")");
    const nlohmann::json set_json = ParseJsonFile(set_file);
    if (!set_json.is_object()) throw DataError(set_file, "must hold a JSON object");
    const std::string set_format = StringField(set_json, "format", set_file);
    if (set_format != kSetFormat)
      throw DataError(set_file, "format is \"" + set_format + "\", expected \"" + kSetFormat + "\"");
    MaskSet set;
    set.image = StringField(set_json, "image", set_file);
    if (set.image != image)
      throw DataError(set_file, "image \"" + set.image + "\" but masks.json lists \"" + image + "\"");
    const long long width = IntField(set_json, "width", set_file), height = IntField(set_json, "height", set_file);
    if (width <= 0 || height <= 0 || width > 1 << 16 || height > 1 << 16)
      throw DataError(set_file, "image size " + std::to_string(width) + "x" + std::to_string(height) + " is invalid");
    set.width = static_cast<int>(width);
    set.height = static_cast<int>(height);
    const auto& masks = Field(set_json, "masks", set_file, "");
    if (!masks.is_array()) throw DataError(set_file, "\"masks\" must be an array");
    if (static_cast<long long>(masks.size()) != count)
      throw DataError(set_file, "holds " + std::to_string(masks.size()) + " masks, masks.json says " +
                                    std::to_string(count));
    // The index entries first, in order; then the PNGs, decoded and checked in parallel (most of
    // the reading time: every mask is a full-image PNG). The error reported is the first in
    // index order whatever the thread count.
    std::set<std::string> files;
    std::vector<std::string> mask_files(masks.size());
    set.masks.resize(masks.size());
    for (std::size_t m = 0; m < masks.size(); ++m) {
      const std::string mwhere = "masks[" + std::to_string(m) + "]: ";
      const auto& entry = masks[m];
      const std::string file = StringField(entry, "file", set_file, mwhere);
      if (!IsPlainName(file)) throw DataError(set_file, mwhere + "\"file\" must be a plain file name");
      if (!files.insert(file).second) throw DataError(set_file, mwhere + "file \"" + file + "\" listed twice");
      Mask& mask = set.masks[m];
      mask.area = IntField(entry, "area", set_file, mwhere);
      const auto& bbox = Field(entry, "bbox", set_file, mwhere);
      auto in_image = [](const nlohmann::json& v) { return IntegerInRange(v, 0, 1 << 16).has_value(); };
      if (!bbox.is_array() || bbox.size() != 4 || !std::all_of(bbox.begin(), bbox.end(), in_image))
        throw DataError(set_file, mwhere + "\"bbox\" must be [x, y, w, h] integers in 0..65536");
      mask.bbox = cv::Rect(bbox[0].get<int>(), bbox[1].get<int>(), bbox[2].get<int>(), bbox[3].get<int>());
      mask.predicted_iou = static_cast<float>(NumberField(entry, "predicted_iou", set_file, mwhere));
      mask.stability_score = static_cast<float>(NumberField(entry, "stability_score", set_file, mwhere));
      mask.level = IntField(entry, "level", set_file, mwhere);
      if (mask.level < 0) throw DataError(set_file, mwhere + "\"level\" must be >= 0");
      mask_files[m] = file;
    }
    std::vector<std::optional<DataError>> errors(masks.size());
    ParallelFor(std::size_t(0), masks.size(), [&](std::size_t m) {
      errors[m] = ReadMaskPixels(dir / set_dir / mask_files[m], set_file,
                                 "masks[" + std::to_string(m) + "]: ", set.width, set.height, &set.masks[m]);
    });
    for (auto& error : errors)
      if (error) throw *error;
    take(std::move(set));
  }
}

void WriteMaskSets(const std::filesystem::path& dir, const std::vector<MaskSet>& sets,
                   const nlohmann::json& provenance) {
  // Each set is checked as it is written; a bad one discards the staging folder.
  WriteMaskSets(
      dir, sets.size(), [&](std::size_t i) { return sets[i]; }, provenance);
}

void WriteMaskSets(const std::filesystem::path& dir_in, std::size_t count,
                   const std::function<MaskSet(std::size_t)>& make, const nlohmann::json& provenance) {
  if (!provenance.is_object() || !provenance.contains("provider") || !provenance["provider"].is_string() ||
      !provenance.contains("options") || !provenance["options"].is_object())
    throw std::invalid_argument("WriteMaskSets: provenance needs \"provider\" (string) and \"options\" (object)");
  if (count == 0) throw std::invalid_argument("WriteMaskSets: no mask sets");

  const std::filesystem::path dir = WithoutTrailingSlash(dir_in);
  std::error_code ec;
  if (std::filesystem::exists(dir)) {
    if (!std::filesystem::is_directory(dir)) throw DataError(dir, "exists and is not a folder");
    if (!std::filesystem::is_empty(dir) && !std::filesystem::exists(dir / "masks.json"))
      throw DataError(dir, "exists and is not a pugs_masks output (no masks.json); remove it or choose another folder");
  }
  // A pugs_masks output holds masks.json and one folder per image: every subfolder is a mask set
  // of a previous run (it goes, as masks.json does); other files are carried over.
  std::set<std::string> previous_sets;
  if (std::filesystem::is_directory(dir, ec))
    for (const auto& entry : std::filesystem::directory_iterator(dir, ec))
      if (entry.is_directory(ec)) previous_sets.insert(entry.path().filename().string());
  auto owned = [&](const std::string& name) { return name == "masks.json" || previous_sets.count(name) > 0; };
  WriteFolderAtomically(
      dir,
      [&](const std::filesystem::path& staging) {
        std::error_code create_ec;
        nlohmann::json index = provenance;
        index["format"] = kSetsFormat;
        index["images"] = nlohmann::json::array();
        std::set<std::string> dirs;
        for (std::size_t i = 0; i < count; ++i) {
          // One set at a time: a scene of hundreds of large images never holds all its masks.
          const MaskSet set = make(i);
          CheckMaskSet(set, &dirs);
          const std::string name = MaskSetDirName(set.image);
          const std::filesystem::path set_dir = staging / name;
          std::filesystem::create_directories(set_dir, create_ec);
          if (create_ec) throw DataError(set_dir, "cannot create folder: " + create_ec.message());
          nlohmann::json set_json = {{"format", kSetFormat},
                                     {"image", set.image},
                                     {"width", set.width},
                                     {"height", set.height},
                                     {"masks", nlohmann::json::array()}};
          // PNG encoding is most of the writing time: in parallel, the first failure reported.
          // One bit per pixel: an eighth of the rows to filter and inflate, which makes reading
          // faster; libpng expands it back to 8-bit 0 / 255 (docs/formats.md).
          std::vector<char> written(set.masks.size(), 0);
          ParallelFor(std::size_t(0), set.masks.size(), [&](std::size_t m) {
            try {
              written[m] = cv::imwrite((set_dir / MaskFileName(m)).string(),
                                       cv::Mat(set.masks[m].pixels != 0), {cv::IMWRITE_PNG_BILEVEL, 1});
            } catch (const cv::Exception&) {
              written[m] = 0;
            }
          });
          for (std::size_t m = 0; m < set.masks.size(); ++m)
            if (!written[m]) throw DataError(set_dir / MaskFileName(m), "cannot write");
          for (std::size_t m = 0; m < set.masks.size(); ++m) {
            const Mask& mask = set.masks[m];
            const std::string file = MaskFileName(m);
            set_json["masks"].push_back(
                {{"file", file},
                 {"area", mask.area},
                 {"bbox", {mask.bbox.x, mask.bbox.y, mask.bbox.width, mask.bbox.height}},
                 {"predicted_iou", mask.predicted_iou},
                 {"stability_score", mask.stability_score},
                 {"level", mask.level}});
          }
          WriteTextAtomically(set_dir / "index.json", set_json.dump(1) + "\n");
          index["images"].push_back({{"image", set.image}, {"dir", name}, {"masks", set.masks.size()}});
        }
        WriteTextAtomically(staging / "masks.json", index.dump(1) + "\n");
      },
      owned);
}

}  // namespace pugs::masks
