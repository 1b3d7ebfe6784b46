// Renders the synthetic test capture of docs/capture.md (a textured object with an ArUco
// marker on a textured table, handheld-like orbit) into OUT_DIR: images/, gt_masks/ and the
// true poses in transforms.json. Also writes OUT_DIR/capture.avi (MJPG) when --video is given.
//   render_capture_fixture OUT_DIR [VIEWS] [--video]
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include <cstring>
#include <iostream>

#include "synthetic_capture.h"

int main(int argc, char** argv) {
  if (argc < 2) {
    std::cerr << "usage: render_capture_fixture OUT_DIR [VIEWS] [--video]\n";
    return 2;
  }
  pugs::capture::test::SyntheticCaptureOptions options;
  bool video = false;
  for (int i = 2; i < argc; ++i) {
    if (std::strcmp(argv[i], "--video") == 0) video = true;
    else options.views = std::atoi(argv[i]);
  }
  const std::filesystem::path out(argv[1]);
  const auto truth = pugs::capture::test::RenderSyntheticCapture(out, options);
  if (video) {
    cv::VideoWriter writer((out / "capture.avi").string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10,
                           cv::Size(options.width, options.height));
    for (const auto& name : truth.names) writer.write(cv::imread((out / "images" / name).string()));
  }
  std::cout << truth.names.size() << " views in " << out << "\n";
  return 0;
}
