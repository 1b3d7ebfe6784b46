#include "pugs/vlm/view_selection.h"

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/options.h"
#include "pugs/vlm/encoding.h"

namespace pugs::vlm {
namespace fs = std::filesystem;
namespace {

bool IsImageFile(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".webp" || ext == ".tif" ||
         ext == ".tiff" || ext == ".bmp";
}

std::vector<fs::path> FramesOfTransforms(const fs::path& scene, const fs::path& transforms_path) {
  nlohmann::json root = nlohmann::json::parse(ReadTextFile(transforms_path), nullptr, false);
  if (root.is_discarded() || !root.is_object() || !root.contains("frames") || !root["frames"].is_array())
    throw DataError(transforms_path, "not a transforms.json with a \"frames\" list");
  std::vector<fs::path> images;
  for (const auto& frame : root["frames"]) {
    if (!frame.is_object() || !frame.contains("file_path") || !frame["file_path"].is_string())
      throw DataError(transforms_path, "a frame has no \"file_path\" string");
    const std::string file = frame["file_path"].get<std::string>();
    fs::path path = scene / file;
    // NeRF-synthetic style file paths omit the extension.
    if (!fs::is_regular_file(path) && fs::is_regular_file(fs::path(path.string() + ".png")))
      path = path.string() + ".png";
    if (!fs::is_regular_file(path)) throw DataError(transforms_path, "frame image '" + file + "' not found");
    images.push_back(path.lexically_normal());
  }
  if (images.empty()) throw DataError(transforms_path, "no frames");
  return images;
}

// 8-bit BGR(A) whatever the file holds (grey, 16-bit, with or without alpha).
cv::Mat ReadImage8(const fs::path& path) {
  cv::Mat image = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  if (image.empty()) throw DataError(path, "cannot read image");
  if (image.depth() == CV_16U) image.convertTo(image, CV_8U, 1.0 / 257.0);
  else if (image.depth() == CV_32F) image.convertTo(image, CV_8U, 255.0);
  else if (image.depth() != CV_8U) throw DataError(path, "unsupported pixel type");
  if (image.channels() == 1) cv::cvtColor(image, image, cv::COLOR_GRAY2BGR);
  else if (image.channels() == 2) throw DataError(path, "unsupported 2-channel image");
  return image;
}

std::size_t MaskArea(const cv::Mat& image) {
  if (image.channels() != 4) return static_cast<std::size_t>(image.total());
  cv::Mat alpha;
  cv::extractChannel(image, alpha, 3);
  return static_cast<std::size_t>(cv::countNonZero(alpha >= 128));
}

// out = alpha * colour + (1 - alpha) * white, so soft mask edges stay smooth.
cv::Mat CompositeOnWhite(const cv::Mat& image) {
  if (image.channels() != 4) return image.clone();
  cv::Mat out(image.rows, image.cols, CV_8UC3);
  for (int y = 0; y < image.rows; ++y) {
    const cv::Vec4b* src = image.ptr<cv::Vec4b>(y);
    cv::Vec3b* dst = out.ptr<cv::Vec3b>(y);
    for (int x = 0; x < image.cols; ++x) {
      const int a = src[x][3];
      for (int c = 0; c < 3; ++c) dst[x][c] = static_cast<uchar>((src[x][c] * a + 255 * (255 - a) + 127) / 255);
    }
  }
  return out;
}

bool NameMatches(const fs::path& path, const std::string& wanted) {
  return path.filename().string() == wanted || path.stem().string() == wanted ||
         path.string() == wanted || path.lexically_normal() == fs::path(wanted).lexically_normal();
}

}  // namespace

bool ViewSelectionOptions::Check() const {
  PUGS_CHECK_OPTION_GE(percentile, 0.0);
  PUGS_CHECK_OPTION_LE(percentile, 1.0);
  PUGS_CHECK_OPTION_GE(max_image_side, 0);
  return true;
}

std::vector<fs::path> ListSceneImages(const fs::path& input) {
  if (fs::is_regular_file(input)) {
    if (!IsImageFile(input)) throw DataError(input, "not an image file (expected .png, .jpg, ...)");
    return {input};
  }
  if (!fs::is_directory(input)) throw DataError(input, "no such file or folder");
  if (fs::is_regular_file(input / "transforms.json")) return FramesOfTransforms(input, input / "transforms.json");
  const fs::path images_dir = fs::is_directory(input / "images") ? input / "images" : input;
  std::vector<fs::path> images;
  for (const auto& entry : fs::directory_iterator(images_dir)) {
    if (entry.is_regular_file() && entry.path().extension() == ".png") images.push_back(entry.path());
  }
  std::sort(images.begin(), images.end());
  if (images.empty()) throw DataError(input, "no transforms.json and no images/*.png");
  return images;
}

std::size_t ChooseViewIndex(const std::vector<ViewArea>& views, double percentile) {
  if (views.empty()) return 0;
  std::vector<std::size_t> order(views.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    if (views[a].mask_area != views[b].mask_area) return views[a].mask_area < views[b].mask_area;
    return views[a].name < views[b].name;
  });
  const auto rank = static_cast<std::size_t>(std::lround(percentile * static_cast<double>(views.size() - 1)));
  return order[std::min(rank, views.size() - 1)];
}

PreparedView PrepareView(const fs::path& input, const ViewSelectionOptions& options) {
  const std::vector<fs::path> images = ListSceneImages(input);
  PreparedView view;
  cv::Mat chosen;
  if (!options.view.empty()) {
    const auto it = std::find_if(images.begin(), images.end(),
                                 [&](const fs::path& p) { return NameMatches(p, options.view); });
    if (it == images.end())
      throw OptionError("--view '" + options.view + "' names no image of " + input.string());
    view.path = *it;
    chosen = ReadImage8(view.path);
    view.mask_area = MaskArea(chosen);
    view.selection = "named with --view";
  } else if (images.size() == 1) {
    view.path = images.front();
    chosen = ReadImage8(view.path);
    view.mask_area = MaskArea(chosen);
    view.selection = "the only image";
  } else {
    std::vector<ViewArea> areas;
    areas.reserve(images.size());
    for (const fs::path& path : images) areas.push_back({path.filename().string(), MaskArea(ReadImage8(path))});
    const std::size_t index = ChooseViewIndex(areas, options.percentile);
    view.path = images[index];
    view.mask_area = areas[index].mask_area;
    chosen = ReadImage8(view.path);
    view.selection = "mask area at the " + std::to_string(static_cast<int>(std::lround(options.percentile * 100))) +
                     "th percentile of " + std::to_string(images.size()) + " views";
  }
  view.name = view.path.filename().string();
  cv::Mat composited = CompositeOnWhite(chosen);
  const int longest = std::max(composited.cols, composited.rows);
  if (options.max_image_side > 0 && longest > options.max_image_side) {
    const double scale = static_cast<double>(options.max_image_side) / longest;
    cv::resize(composited, composited, cv::Size(), scale, scale, cv::INTER_AREA);
  }
  view.width = composited.cols;
  view.height = composited.rows;
  std::vector<uchar> png;
  // A fixed compression level keeps the bytes (and so the cache key) stable.
  if (!cv::imencode(".png", composited, png, {cv::IMWRITE_PNG_COMPRESSION, 6}))
    throw DataError(view.path, "cannot encode the view as PNG");
  view.png.assign(png.begin(), png.end());
  view.png_sha256 = Sha256Hex(view.png);
  return view;
}

}  // namespace pugs::vlm
