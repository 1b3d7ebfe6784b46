#include "pugs/masks/sam_import.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdint>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"

namespace pugs::masks {
namespace {

// SAM's bbox is [x0, y0, x1 - x0, y1 - y0] with x1, y1 the last inside column and row
// (segment_anything.utils.amg: batched_mask_to_box, box_xyxy_to_xywh); [0, 0, 0, 0] if empty.
bool SamBoxMatches(const cv::Rect& tight, const std::vector<double>& box) {
  if (box.size() != 4) return false;
  const std::vector<double> sam = tight.area() == 0 ? std::vector<double>{0, 0, 0, 0}
                                                   : std::vector<double>{double(tight.x), double(tight.y),
                                                                         double(tight.width - 1), double(tight.height - 1)};
  return box == sam;
}

void CheckAgainstPixels(const Mask& mask, long long area, const std::vector<double>& box,
                        const std::filesystem::path& file, const std::string& what) {
  if (area != mask.area)
    throw DataError(file, what + ": area " + std::to_string(area) + " but the mask has " + std::to_string(mask.area) +
                              " pixels");
  if (!SamBoxMatches(mask.bbox, box)) throw DataError(file, what + ": bbox does not match the mask's pixels");
}

std::vector<std::string> SplitCsvLine(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream stream(line);
  std::string field;
  while (std::getline(stream, field, ',')) fields.push_back(field);
  if (!line.empty() && line.back() == ',') fields.emplace_back();
  return fields;
}

double ParseNumber(const std::string& text, const std::filesystem::path& file, const std::string& what) {
  try {
    std::size_t used = 0;
    const double value = std::stod(text, &used);
    if (used != text.size()) throw std::invalid_argument(text);
    return value;
  } catch (const std::exception&) {
    throw DataError(file, what + ": '" + text + "' is not a number");
  }
}

MaskSet ImportFolder(const std::filesystem::path& folder, const std::string& image, int width, int height) {
  const std::filesystem::path csv = folder / "metadata.csv";
  std::stringstream text(ReadTextFile(csv));
  std::string line;
  if (!std::getline(text, line)) throw DataError(csv, "empty file");
  if (!line.empty() && line.back() == '\r') line.pop_back();
  const std::vector<std::string> header = SplitCsvLine(line);
  std::map<std::string, std::size_t> column;
  for (std::size_t i = 0; i < header.size(); ++i) column[header[i]] = i;
  for (const char* needed : {"id", "area", "bbox_x0", "bbox_y0", "bbox_w", "bbox_h", "predicted_iou", "stability_score"})
    if (!column.count(needed))
      throw DataError(csv, std::string("header lacks the column '") + needed + "' (not SAM amg.py metadata)");
  MaskSet set{image, width, height, {}};
  int row = 1;
  while (std::getline(text, line)) {
    ++row;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    const std::vector<std::string> fields = SplitCsvLine(line);
    const std::string what = "row " + std::to_string(row);
    if (fields.size() != header.size())
      throw DataError(csv, what + ": " + std::to_string(fields.size()) + " fields, the header has " +
                               std::to_string(header.size()));
    auto number = [&](const char* name) { return ParseNumber(fields[column[name]], csv, what + " " + name); };
    const double id = number("id");
    if (id < 0 || id != static_cast<long long>(id)) throw DataError(csv, what + ": id must be a non-negative integer");
    const std::filesystem::path png = folder / (std::to_string(static_cast<long long>(id)) + ".png");
    if (!std::filesystem::exists(png)) throw DataError(png, "missing (listed in " + csv.string() + ")");
    cv::Mat pixels = cv::imread(png.string(), cv::IMREAD_UNCHANGED);
    if (pixels.empty()) throw DataError(png, "cannot be decoded as an image");
    if (pixels.channels() > 1) {
      std::vector<cv::Mat> channels;
      cv::split(pixels, channels);
      pixels = channels[0];
      for (std::size_t c = 1; c < channels.size(); ++c) pixels = cv::max(pixels, channels[c]);
    }
    if (pixels.cols != width || pixels.rows != height)
      throw DataError(png, "mask is " + std::to_string(pixels.cols) + "x" + std::to_string(pixels.rows) +
                               ", the image " + image + " is " + std::to_string(width) + "x" + std::to_string(height));
    Mask mask = MakeMask(pixels, static_cast<float>(number("predicted_iou")), static_cast<float>(number("stability_score")), 0);
    CheckAgainstPixels(mask, static_cast<long long>(number("area")),
                       {number("bbox_x0"), number("bbox_y0"), number("bbox_w"), number("bbox_h")}, csv, what);
    set.masks.push_back(std::move(mask));
  }
  if (set.masks.empty()) throw DataError(csv, "lists no masks (empty mask set)");
  return set;
}

MaskSet ImportRleJson(const std::filesystem::path& file, const std::string& image, int width, int height) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(ReadTextFile(file));
  } catch (const nlohmann::json::exception& e) {  // parse errors and numbers out of range
    throw DataError(file, std::string("not valid JSON: ") + e.what());
  }
  if (!doc.is_array()) throw DataError(file, "must be a list of SAM annotations");
  if (doc.empty()) throw DataError(file, "lists no masks (empty mask set)");
  MaskSet set{image, width, height, {}};
  for (std::size_t i = 0; i < doc.size(); ++i) {
    const std::string what = "annotation " + std::to_string(i);
    const auto& a = doc[i];
    try {
      const auto& segmentation = a.at("segmentation");
      const auto& size = segmentation.at("size");
      Rle rle;
      const bool pair = size.is_array() && size.size() == 2;
      const auto rows = pair ? IntegerInRange(size[0], 1, 1 << 16) : std::nullopt;
      const auto cols = pair ? IntegerInRange(size[1], 1, 1 << 16) : std::nullopt;
      if (!rows || !cols)
        throw DataError(file, what + ": \"size\" must be [height, width], positive integers up to 65536");
      rle.height = static_cast<int>(*rows);
      rle.width = static_cast<int>(*cols);
      if (rle.width != width || rle.height != height)
        throw DataError(file, what + ": mask is " + std::to_string(rle.width) + "x" + std::to_string(rle.height) +
                                  ", the image " + image + " is " + std::to_string(width) + "x" + std::to_string(height));
      const auto& counts = segmentation.at("counts");
      if (counts.is_string()) {
        rle.counts = DecodeRleString(counts.get<std::string>());
      } else if (counts.is_array()) {
        for (const auto& c : counts) {
          const auto run = IntegerInRange(c, 0, std::numeric_limits<std::uint32_t>::max());
          if (!run) throw std::invalid_argument("a run that is negative, not an integer or past 2^32 - 1");
          rle.counts.push_back(static_cast<std::uint32_t>(*run));
        }
      } else {
        throw std::invalid_argument("counts must be a string or a list");
      }
      Mask mask = MakeMask(DecodeRle(rle), a.at("predicted_iou").get<float>(), a.at("stability_score").get<float>(), 0);
      const auto area = IntegerInRange(a.at("area"), 0, std::numeric_limits<int>::max());
      if (!area) throw DataError(file, what + ": \"area\" must be a non-negative integer");
      CheckAgainstPixels(mask, *area, a.at("bbox").get<std::vector<double>>(), file, what);
      set.masks.push_back(std::move(mask));
    } catch (const nlohmann::json::exception& e) {
      throw DataError(file, what + ": " + e.what());
    } catch (const std::invalid_argument& e) {
      throw DataError(file, what + ": bad RLE: " + e.what());
    }
  }
  return set;
}

}  // namespace

std::vector<std::uint32_t> DecodeRleString(const std::string& s) {
  std::vector<std::uint32_t> counts;
  std::size_t p = 0;
  while (p < s.size()) {
    long long x = 0;
    int k = 0;
    bool more = true;
    while (more) {
      if (p >= s.size()) throw std::invalid_argument("counts string ends inside a number");
      const int c = static_cast<unsigned char>(s[p]) - 48;
      if (c < 0 || c > 63) throw std::invalid_argument("counts string has a character outside '0'..'o'");
      if (k > 6) throw std::invalid_argument("counts string holds a number that is too long");
      x |= static_cast<long long>(c & 0x1f) << (5 * k);
      more = (c & 0x20) != 0;
      ++p;
      ++k;
      if (!more && (c & 0x10)) x |= -1LL << (5 * k);
    }
    if (counts.size() > 2) x += counts[counts.size() - 2];
    if (x < 0 || x > 0xffffffffLL) throw std::invalid_argument("counts string decodes to a negative run");
    counts.push_back(static_cast<std::uint32_t>(x));
  }
  return counts;
}

std::string EncodeRleString(const std::vector<std::uint32_t>& counts) {
  std::string s;
  for (std::size_t i = 0; i < counts.size(); ++i) {
    long long x = counts[i];
    if (i > 2) x -= counts[i - 2];
    bool more = true;
    while (more) {
      int c = static_cast<int>(x & 0x1f);
      x >>= 5;  // arithmetic shift: negative differences stay negative
      more = (c & 0x10) ? x != -1 : x != 0;
      if (more) c |= 0x20;
      s.push_back(static_cast<char>(c + 48));
    }
  }
  return s;
}

Rle EncodeRle(const cv::Mat1b& mask) {
  Rle rle{mask.rows, mask.cols, {}};
  bool value = false;
  std::uint32_t run = 0;
  for (int x = 0; x < mask.cols; ++x)
    for (int y = 0; y < mask.rows; ++y) {
      const bool inside = mask(y, x) != 0;
      if (inside != value) {
        rle.counts.push_back(run);
        run = 0;
        value = inside;
      }
      ++run;
    }
  rle.counts.push_back(run);
  return rle;
}

cv::Mat1b DecodeRle(const Rle& rle) {
  if (rle.width <= 0 || rle.height <= 0) throw std::invalid_argument("size must be positive");
  const std::size_t total = static_cast<std::size_t>(rle.width) * rle.height;
  std::size_t sum = 0;
  for (std::uint32_t c : rle.counts) sum += c;
  if (sum != total)
    throw std::invalid_argument("runs add up to " + std::to_string(sum) + " pixels, the size is " + std::to_string(total));
  cv::Mat1b mask = cv::Mat1b::zeros(rle.height, rle.width);
  std::size_t index = 0;
  bool inside = false;
  for (std::uint32_t c : rle.counts) {
    if (inside)
      for (std::size_t i = index; i < index + c; ++i)
        mask(static_cast<int>(i % rle.height), static_cast<int>(i / rle.height)) = 255;
    index += c;
    inside = !inside;
  }
  return mask;
}

MaskSet ImportSamMasks(const std::filesystem::path& root, const std::string& image, int width, int height) {
  const std::string stem = MaskSetDirName(image);
  const std::filesystem::path folder = root / stem;
  const std::filesystem::path json = root / (stem + ".json");
  if (std::filesystem::exists(folder / "metadata.csv")) return ImportFolder(folder, image, width, height);
  if (std::filesystem::exists(json)) return ImportRleJson(json, image, width, height);
  throw DataError(root, "no SAM output for image " + image + ": expected " + (folder / "metadata.csv").string() +
                            " (amg.py PNG folder) or " + json.string() + " (amg.py --convert-to-rle)");
}

}  // namespace pugs::masks
