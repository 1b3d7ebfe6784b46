#include "pugs/io/image.h"

#include <algorithm>
#include <fstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"

namespace pugs::io {
namespace {

cv::Mat OpenCvCameraMatrix(const Camera& camera) {
  // OpenCV puts pixel centres at integers, COLMAP (and pugs) at +0.5.
  return (cv::Mat_<double>(3, 3) << camera.fx(), 0, camera.cx() - 0.5, 0, camera.fy(), camera.cy() - 0.5, 0, 0, 1);
}

cv::Mat Undistort(const cv::Mat& source, const Camera& distorted, const Camera& pinhole) {
  const auto coefficients = distorted.OpenCvDistortion();
  cv::Mat map_x, map_y;
  const cv::Size size(pinhole.width, pinhole.height);
  if (distorted.model == CameraModel::kOpenCvFisheye) {
    cv::fisheye::initUndistortRectifyMap(OpenCvCameraMatrix(distorted), cv::Mat(*coefficients), cv::Mat(),
                                         OpenCvCameraMatrix(pinhole), size, CV_32FC1, map_x, map_y);
  } else {
    cv::initUndistortRectifyMap(OpenCvCameraMatrix(distorted), cv::Mat(*coefficients), cv::Mat(),
                                OpenCvCameraMatrix(pinhole), size, CV_32FC1, map_x, map_y);
  }
  cv::Mat result;
  cv::remap(source, result, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  return result;
}

}  // namespace

Image LoadImage(const std::filesystem::path& path, int downscale) {
  if (downscale < 1) throw OptionError("downscale factor must be >= 1, got " + std::to_string(downscale));
  if (!std::filesystem::exists(path)) throw DataError(path, "image does not exist");
  cv::Mat raw = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  if (raw.empty()) throw DataError(path, "cannot decode image (corrupt or unsupported format)");
  double scale = 1.0;
  switch (raw.depth()) {
    case CV_8U: scale = 1.0 / 255.0; break;
    case CV_16U: scale = 1.0 / 65535.0; break;
    case CV_32F: scale = 1.0; break;
    default: throw DataError(path, "unsupported pixel depth (expected 8 or 16 bit, or float)");
  }
  cv::Mat as_float;
  raw.convertTo(as_float, CV_32F, scale);
  Image image;
  switch (as_float.channels()) {
    case 1: cv::cvtColor(as_float, image.rgb, cv::COLOR_GRAY2RGB); break;
    case 3: cv::cvtColor(as_float, image.rgb, cv::COLOR_BGR2RGB); break;
    case 4: {
      std::vector<cv::Mat> channels;
      cv::split(as_float, channels);
      image.alpha = channels[3];
      channels.pop_back();
      cv::Mat bgr;
      cv::merge(channels, bgr);
      cv::cvtColor(bgr, image.rgb, cv::COLOR_BGR2RGB);
      break;
    }
    default: throw DataError(path, "unsupported channel count " + std::to_string(as_float.channels()));
  }
  if (downscale > 1) {
    const cv::Size size(image.rgb.cols / downscale, image.rgb.rows / downscale);
    if (size.width < 1 || size.height < 1) throw OptionError("downscale factor too large for " + path.string());
    cv::resize(image.rgb, image.rgb, size, 0, 0, cv::INTER_AREA);
    if (image.has_alpha()) cv::resize(image.alpha, image.alpha, size, 0, 0, cv::INTER_AREA);
  }
  return image;
}

int DownscaleToFit(int width, int height, int max_side, int requested) {
  if (requested < 1) throw OptionError("downscale factor must be >= 1, got " + std::to_string(requested));
  if (max_side < 0) throw OptionError("the largest image side must be >= 0, got " + std::to_string(max_side));
  const int side = std::max(width, height);
  if (max_side == 0 || side <= max_side) return requested;
  // floor(side / f) <= max_side  <=>  f > side / (max_side + 1).
  return std::max(requested, side / (max_side + 1) + 1);
}

Image LoadViewImage(const View& view, int downscale, Camera* camera_out) {
  Image image = LoadImage(view.image_path, 1);
  const Camera& taken_with = view.distorted_camera ? *view.distorted_camera : view.camera;
  if (image.rgb.cols != taken_with.width || image.rgb.rows != taken_with.height)
    throw DataError(view.image_path, "image is " + std::to_string(image.rgb.cols) + "x" + std::to_string(image.rgb.rows) +
                                         " but its camera says " + std::to_string(taken_with.width) + "x" +
                                         std::to_string(taken_with.height));
  if (view.distorted_camera) {
    image.rgb = Undistort(image.rgb, *view.distorted_camera, view.camera);
    if (image.has_alpha()) image.alpha = Undistort(image.alpha, *view.distorted_camera, view.camera);
  }
  if (downscale > 1) {
    const cv::Size size(image.rgb.cols / downscale, image.rgb.rows / downscale);
    cv::resize(image.rgb, image.rgb, size, 0, 0, cv::INTER_AREA);
    if (image.has_alpha()) cv::resize(image.alpha, image.alpha, size, 0, 0, cv::INTER_AREA);
  }
  if (camera_out) *camera_out = downscale > 1 ? view.camera.Downscaled(downscale) : view.camera;
  return image;
}

void CompositeOnBackground(Image& image, const cv::Vec3f& background_rgb) {
  if (!image.has_alpha()) return;
  for (int r = 0; r < image.rgb.rows; ++r) {
    auto* rgb = image.rgb.ptr<cv::Vec3f>(r);
    const float* alpha = image.alpha.ptr<float>(r);
    for (int c = 0; c < image.rgb.cols; ++c) rgb[c] = rgb[c] * alpha[c] + background_rgb * (1.0f - alpha[c]);
  }
}

void SaveImagePng(const std::filesystem::path& path, const Image& image) {
  cv::Mat bgr;
  cv::cvtColor(image.rgb, bgr, cv::COLOR_RGB2BGR);
  cv::Mat out;
  if (image.has_alpha()) {
    std::vector<cv::Mat> channels;
    cv::split(bgr, channels);
    channels.push_back(image.alpha);
    cv::merge(channels, out);
  } else {
    out = bgr;
  }
  out.convertTo(out, CV_8U, 255.0);
  WriteFileAtomically(path, [&](const std::filesystem::path& tmp) {
    // The temporary name ends in .tmp, so name the encoder explicitly.
    std::vector<uchar> bytes;
    if (!cv::imencode(".png", out, bytes)) throw DataError(path, "PNG encoding failed");
    std::ofstream file(tmp, std::ios::binary);
    file.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    if (!file) throw DataError(path, "write failed (disk full?)");
  });
}

}  // namespace pugs::io
