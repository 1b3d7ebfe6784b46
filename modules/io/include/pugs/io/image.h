/// \file image.h
/// \brief Images through OpenCV: RGB as float in [0, 1] (RGB order, not OpenCV's BGR), with
/// the alpha channel kept as the object mask.
#pragma once

#include <opencv2/core.hpp>

#include <filesystem>

#include "pugs/io/scene.h"

namespace pugs::io {

struct Image {
  cv::Mat rgb;    ///< CV_32FC3, RGB order, values in [0, 1].
  cv::Mat alpha;  ///< CV_32FC1 in [0, 1]; empty when the file has no alpha channel.
  bool has_alpha() const { return !alpha.empty(); }
};

/// \brief Loads an 8- or 16-bit grey/RGB/RGBA image, downscaled by an integer factor with
/// area averaging (factor 1 = full size). Throws DataError naming the file.
Image LoadImage(const std::filesystem::path& path, int downscale = 1);

/// \brief The smallest integer downscale factor (at least `requested`, itself >= 1) at which a
/// `width` x `height` image's longer side is at most `max_side` pixels; `max_side` 0 = no limit.
/// LoadImage and LoadViewImage give floor(side / factor) pixels.
int DownscaleToFit(int width, int height, int max_side, int requested = 1);

/// \brief Loads a view's image, undistorted to `view.camera` if the view has a distorted
/// camera, and downscaled; `camera_out` (optional) receives the matching camera.
Image LoadViewImage(const View& view, int downscale = 1, Camera* camera_out = nullptr);

/// \brief rgb * alpha + background * (1 - alpha), in place; no-op without alpha.
void CompositeOnBackground(Image& image, const cv::Vec3f& background_rgb);

/// \brief Writes an 8-bit PNG (RGB or RGBA if alpha present) atomically.
void SaveImagePng(const std::filesystem::path& path, const Image& image);

}  // namespace pugs::io
