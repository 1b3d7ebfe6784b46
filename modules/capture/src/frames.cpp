#include "pugs/capture/frames.h"

#include <nlohmann/json.hpp>
#include <opencv2/core/utils/logger.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"

namespace pugs::capture {
namespace {

bool IsImageFile(const std::filesystem::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".jpg" || ext == ".jpeg" || ext == ".png";
}

cv::Mat Downscaled(const cv::Mat& image, int max_size) {
  const int longer = std::max(image.cols, image.rows);
  if (max_size <= 0 || longer <= max_size) return image;
  const double factor = static_cast<double>(max_size) / longer;
  cv::Mat out;
  cv::resize(image, out, cv::Size(std::lround(image.cols * factor), std::lround(image.rows * factor)), 0, 0,
             cv::INTER_AREA);
  return out;
}

// Reads frames one at a time from a video or a sorted image folder.
class FrameSource {
 public:
  FrameSource(const std::filesystem::path& input) : input_(input) {
    if (std::filesystem::is_directory(input)) {
      for (const auto& entry : std::filesystem::directory_iterator(input))
        if (entry.is_regular_file() && IsImageFile(entry.path())) files_.push_back(entry.path());
      std::sort(files_.begin(), files_.end());
      if (files_.empty()) throw DataError(input, "no .jpg, .jpeg or .png images in this folder");
      // Photos keep their stem as frame name (<stem>.png): two with one stem would overwrite.
      std::map<std::string, std::string> file_of_stem;
      for (const auto& file : files_) {
        const auto [it, inserted] = file_of_stem.emplace(file.stem().string(), file.filename().string());
        if (!inserted)
          throw DataError(input, "'" + it->second + "' and '" + file.filename().string() +
                                     "' share the stem '" + it->first +
                                     "': their frames would overwrite each other (rename one)");
      }
    } else if (std::filesystem::is_regular_file(input)) {
      video_ = true;
      // File backends only, in OpenCV's own order: CAP_ANY would also try gPhoto2, which
      // probes every USB device for a camera on each failed open (slow, and it leaks).
      // The backends that fail print their own warnings (FFmpeg through av_log, which OpenCV
      // sets from OPENCV_FFMPEG_LOGLEVEL when it first loads it; GStreamer through OpenCV's
      // log): silenced, so a bad video gives our one-line error only. A user's own
      // OPENCV_FFMPEG_LOGLEVEL is kept, for debugging.
      ::setenv("OPENCV_FFMPEG_LOGLEVEL", "-8", /*overwrite=*/0);  // AV_LOG_QUIET
      const cv::utils::logging::LogLevel previous = cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
      for (const int backend : {cv::CAP_FFMPEG, cv::CAP_GSTREAMER, cv::CAP_OPENCV_MJPEG})
        if (capture_.open(input.string(), backend)) break;
      cv::utils::logging::setLogLevel(previous);
      if (!capture_.isOpened())
        throw DataError(input, "cannot decode this video (OpenCV's video I/O could not open it; convert it to "
                               "H.264 MP4 or extract the frames to a folder)");
    } else {
      throw DataError(input, "no such video file or image folder");
    }
  }
  bool video() const { return video_; }
  // Frames expected (the container's count for a video, which may be approximate).
  long Total() {
    if (!video_) return static_cast<long>(files_.size());
    return std::max(1L, static_cast<long>(capture_.get(cv::CAP_PROP_FRAME_COUNT)));
  }
  // Next frame (BGR) and its source name; false at the end.
  bool Next(cv::Mat* frame, std::string* source) {
    if (video_) {
      if (!capture_.read(*frame) || frame->empty()) return false;
      *source = "frame " + std::to_string(index_++);
      if (frame->channels() == 1) cv::cvtColor(*frame, *frame, cv::COLOR_GRAY2BGR);
      return true;
    }
    if (index_ >= static_cast<long>(files_.size())) return false;
    const std::filesystem::path& file = files_[index_++];
    *frame = cv::imread(file.string(), cv::IMREAD_COLOR);
    if (frame->empty()) throw DataError(file, "cannot decode this image");
    *source = file.filename().string();
    return true;
  }

 private:
  std::filesystem::path input_;
  bool video_ = false;
  cv::VideoCapture capture_;
  std::vector<std::filesystem::path> files_;
  long index_ = 0;
};

}  // namespace

int FrameReport::KeptCount() const {
  return static_cast<int>(std::count_if(candidates.begin(), candidates.end(), [](const FrameRecord& r) { return r.kept; }));
}

double Sharpness(const cv::Mat& image) {
  cv::Mat grey, laplacian;
  if (image.channels() == 3) cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  else grey = image;
  cv::Laplacian(grey, laplacian, CV_64F, 1);
  cv::Scalar mean, stddev;
  cv::meanStdDev(laplacian, mean, stddev);
  return stddev[0] * stddev[0];
}

FrameReport ExtractFrames(const std::filesystem::path& input, const std::filesystem::path& out_folder,
                          const FrameOptions& options) {
  CheckOptions(options);
  FrameSource source(input);
  FrameReport report;
  report.input = input.string();
  report.video = source.video();
  const std::filesystem::path target = std::filesystem::absolute(out_folder).lexically_normal();
  auto fail = [&](const std::string& problem) { throw DataError(input, problem); };
  // The folder is written as a whole: every image in it is a frame of this run (a previous
  // run's frames go with its frames.json); other files are carried over.
  auto owned = [](const std::string& name) { return name == "frames.json" || IsImageFile(name); };
  WriteFolderAtomically(
      target,
      [&](const std::filesystem::path& staging) {
        // One candidate per window: the sharpest frame, written at once (videos do not fit in memory).
        cv::Mat frame, best;
        std::string name;
        FrameRecord window_best;
        long in_window = 0;
        auto flush = [&] {
          if (in_window == 0) return;
          // Video frames are named by their frame number, photos keep their stem.
          window_best.name = report.video
                                 ? cv::format("frame_%06ld.png", window_best.index)
                                 : std::filesystem::path(window_best.source).stem().string() + ".png";
          if (!cv::imwrite((staging / window_best.name).string(), best))
            fail("cannot write " + (staging / window_best.name).string());
          report.candidates.push_back(window_best);
          in_window = 0;
        };
        ProgressReporter progress("Reading frames", static_cast<std::size_t>(source.Total()));
        while (source.Next(&frame, &name)) {
          frame = Downscaled(frame, options.max_size);
          if (report.width == 0) {
            report.width = frame.cols;
            report.height = frame.rows;
          } else if (frame.cols != report.width || frame.rows != report.height) {
            fail("'" + name + "' is " + std::to_string(frame.cols) + "x" + std::to_string(frame.rows) +
                 ", the first frame " + std::to_string(report.width) + "x" + std::to_string(report.height) +
                 ": all frames must have one size");
          }
          const double sharpness = Sharpness(frame);
          if (in_window == 0 || sharpness > window_best.sharpness) {
            window_best = FrameRecord{report.frames_read, name, sharpness, false, "", ""};
            frame.copyTo(best);
          }
          ++report.frames_read;
          if (++in_window == options.every) flush();
          if (report.frames_read % 10 == 0)
            progress.Update(std::min<long>(report.frames_read, source.Total() - 1));
        }
        flush();
        progress.Finish();
        if (report.video && report.frames_read == 0)
          fail(
              "cannot decode this video: no frame could be read (convert it to H.264 MP4 or extract the "
              "frames to a folder)");
        std::vector<double> values;
        for (const auto& c : report.candidates) values.push_back(c.sharpness);
        std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
        report.median_sharpness = values[values.size() / 2];
        report.threshold = options.blur_ratio * report.median_sharpness;
        std::vector<int> kept;
        for (std::size_t i = 0; i < report.candidates.size(); ++i) {
          FrameRecord& c = report.candidates[i];
          c.kept = c.sharpness >= report.threshold;
          if (!c.kept)
            c.reason = "blurred";
          else
            kept.push_back(static_cast<int>(i));
        }
        if (options.max_frames > 0 && static_cast<int>(kept.size()) > options.max_frames) {
          std::vector<bool> keep(kept.size(), false);
          for (int j = 0; j < options.max_frames; ++j)
            keep[static_cast<std::size_t>(std::floor((j + 0.5) * kept.size() / options.max_frames))] = true;
          for (std::size_t j = 0; j < kept.size(); ++j)
            if (!keep[j]) {
              report.candidates[kept[j]].kept = false;
              report.candidates[kept[j]].reason = "max_frames";
            }
        }
        for (FrameRecord& c : report.candidates) {
          if (!c.kept) {
            std::filesystem::remove(staging / c.name);
            c.name.clear();
          }
        }
        if (report.KeptCount() < 3)
          fail("only " + std::to_string(report.KeptCount()) + " sharp frames of " +
               std::to_string(report.frames_read) +
               " (need at least 3; film more slowly, use a smaller --every or a lower --blur-ratio)");
        WriteTextAtomically(staging / "frames.json", FrameReportJson(report));
      },
      owned);
  return report;
}

std::string FrameReportJson(const FrameReport& report) {
  nlohmann::json doc;
  doc["format"] = "pugs.frames/1";
  doc["input"] = report.input;
  doc["video"] = report.video;
  doc["frames_read"] = report.frames_read;
  doc["width"] = report.width;
  doc["height"] = report.height;
  doc["median_sharpness"] = report.median_sharpness;
  doc["threshold"] = report.threshold;
  doc["kept"] = report.KeptCount();
  nlohmann::json list = nlohmann::json::array();
  for (const FrameRecord& c : report.candidates) {
    nlohmann::json item{{"index", c.index}, {"source", c.source}, {"sharpness", c.sharpness}, {"kept", c.kept}};
    if (c.kept) item["name"] = c.name;
    else item["reason"] = c.reason;
    list.push_back(item);
  }
  doc["candidates"] = list;
  return doc.dump(2) + "\n";
}

}  // namespace pugs::capture
