/// \file frames.h
/// \brief Frames for structure from motion from a video or a folder of photos: every k-th frame
/// (the sharpest of each window of k consecutive frames), blurred ones dropped by the variance of
/// the Laplacian relative to the median of the candidates, optional downscale.
///
/// \code
///   pugs::capture::FrameOptions options;
///   options.every = 5;  // 30 fps video -> 6 frames per second
///   const auto report = pugs::capture::ExtractFrames("phone.mp4", "work/frames", options);
/// \endcode
#pragma once

#include <opencv2/core.hpp>

#include <filesystem>
#include <string>
#include <vector>

#include "pugs/core/options.h"

namespace pugs::capture {

struct FrameOptions {
  /// Window length k: of every k consecutive frames the sharpest one is a candidate.
  int every = 1;
  /// A candidate whose sharpness is below this fraction of the candidates' median is dropped.
  double blur_ratio = 0.4;
  /// Downscale so that the longer image side is at most this many pixels (0 = keep).
  int max_size = 1600;
  /// Keep at most this many frames, evenly spread over the kept ones (0 = all).
  int max_frames = 0;
  bool Check() const {
    PUGS_CHECK_OPTION_GE(every, 1);
    PUGS_CHECK_OPTION_GE(blur_ratio, 0.0);
    PUGS_CHECK_OPTION_LT(blur_ratio, 1.0);
    PUGS_CHECK_OPTION(max_size == 0 || max_size >= 64, "max_size must be 0 (keep) or at least 64");
    PUGS_CHECK_OPTION_GE(max_frames, 0);
    return true;
  }
};

struct FrameRecord {
  long index = 0;          ///< Frame number in the video, or position in the sorted folder.
  std::string source;      ///< Input file name (folder input) or "frame <index>" (video).
  double sharpness = 0.0;  ///< Variance of the Laplacian of the grey frame (after downscale).
  bool kept = false;
  std::string reason;      ///< Why a candidate was dropped ("blurred", "max_frames"); empty if kept.
  std::string name;        ///< Output file name when kept.
};

struct FrameReport {
  std::string input;
  bool video = false;
  long frames_read = 0;         ///< Frames decoded (video) or images read (folder).
  double median_sharpness = 0;  ///< Of the candidates.
  double threshold = 0;         ///< blur_ratio * median.
  int width = 0, height = 0;    ///< Size of the written frames.
  std::vector<FrameRecord> candidates;  ///< One per window of `every` frames.
  int KeptCount() const;
};

/// \brief Variance of the Laplacian (3x3 kernel) of the grey image: the standard focus measure
/// (Pech-Pacheco et al. 2000). Accepts 8-bit grey or BGR.
double Sharpness(const cv::Mat& image);

/// \brief Reads a video (any format OpenCV's video I/O decodes) or a folder of .jpg/.jpeg/.png
/// images (sorted by name) and writes the kept frames as PNG to `out_folder` (written as a whole,
/// core's WriteFolderAtomically: a previous run's images and frames.json go, other files stay)
/// with `frames.json` (FrameReport) beside them. Throws DataError naming the input for an undecodable video, an empty folder, images of
/// different sizes, or when fewer than 3 frames survive.
FrameReport ExtractFrames(const std::filesystem::path& input, const std::filesystem::path& out_folder,
                          const FrameOptions& options);

/// \brief The report as JSON text (format "pugs.frames/1").
std::string FrameReportJson(const FrameReport& report);

}  // namespace pugs::capture
