#include "pugs/io/camera.h"

#include <array>
#include <cmath>
#include <sstream>

#include "pugs/core/format.h"

namespace pugs::io {
namespace {

struct ModelInfo {
  CameraModel model;
  const char* name;
  int param_count;
};

constexpr std::array<ModelInfo, 11> kModels = {{
    {CameraModel::kSimplePinhole, "SIMPLE_PINHOLE", 3},
    {CameraModel::kPinhole, "PINHOLE", 4},
    {CameraModel::kSimpleRadial, "SIMPLE_RADIAL", 4},
    {CameraModel::kRadial, "RADIAL", 5},
    {CameraModel::kOpenCv, "OPENCV", 8},
    {CameraModel::kOpenCvFisheye, "OPENCV_FISHEYE", 8},
    {CameraModel::kFullOpenCv, "FULL_OPENCV", 12},
    {CameraModel::kFov, "FOV", 5},
    {CameraModel::kSimpleRadialFisheye, "SIMPLE_RADIAL_FISHEYE", 4},
    {CameraModel::kRadialFisheye, "RADIAL_FISHEYE", 5},
    {CameraModel::kThinPrismFisheye, "THIN_PRISM_FISHEYE", 12},
}};

bool SingleFocal(CameraModel m) {
  return m == CameraModel::kSimplePinhole || m == CameraModel::kSimpleRadial ||
         m == CameraModel::kRadial || m == CameraModel::kSimpleRadialFisheye ||
         m == CameraModel::kRadialFisheye;
}

}  // namespace

std::optional<std::string> CameraModelName(int model_id) {
  for (const auto& m : kModels)
    if (static_cast<int>(m.model) == model_id) return std::string(m.name);
  return std::nullopt;
}

std::optional<CameraModel> CameraModelFromName(const std::string& name) {
  for (const auto& m : kModels)
    if (name == m.name) return m.model;
  return std::nullopt;
}

int CameraModelParamCount(CameraModel model) {
  for (const auto& m : kModels)
    if (m.model == model) return m.param_count;
  return 0;
}

Camera Camera::Pinhole(int width, int height, double fx, double fy, double cx, double cy) {
  Camera camera;
  camera.model = CameraModel::kPinhole;
  camera.width = width;
  camera.height = height;
  camera.params = {fx, fy, cx, cy};
  return camera;
}

double Camera::fx() const { return params.at(0); }
double Camera::fy() const { return SingleFocal(model) ? params.at(0) : params.at(1); }
double Camera::cx() const { return SingleFocal(model) ? params.at(1) : params.at(2); }
double Camera::cy() const { return SingleFocal(model) ? params.at(2) : params.at(3); }

bool Camera::IsPinhole() const {
  if (model == CameraModel::kSimplePinhole || model == CameraModel::kPinhole) return true;
  const std::size_t first_extra = SingleFocal(model) ? 3 : 4;
  for (std::size_t i = first_extra; i < params.size(); ++i)
    if (params[i] != 0.0) return false;
  // FOV's omega = 0 is pinhole too; fisheye models are never pinhole even with zero k.
  return model != CameraModel::kOpenCvFisheye && model != CameraModel::kSimpleRadialFisheye &&
         model != CameraModel::kRadialFisheye && model != CameraModel::kThinPrismFisheye;
}

std::optional<std::vector<double>> Camera::OpenCvDistortion() const {
  switch (model) {
    case CameraModel::kSimplePinhole:
    case CameraModel::kPinhole:
      return std::vector<double>{0, 0, 0, 0};
    case CameraModel::kSimpleRadial:
      return std::vector<double>{params[3], 0, 0, 0};
    case CameraModel::kRadial:
      return std::vector<double>{params[3], params[4], 0, 0};
    case CameraModel::kOpenCv:
      return std::vector<double>{params[4], params[5], params[6], params[7]};
    case CameraModel::kFullOpenCv:
      // COLMAP: k1 k2 p1 p2 k3 k4 k5 k6 is exactly OpenCV's rational model order.
      return std::vector<double>(params.begin() + 4, params.end());
    case CameraModel::kOpenCvFisheye:
      return std::vector<double>{params[4], params[5], params[6], params[7]};
    default:
      return std::nullopt;
  }
}

Camera Camera::PinholePart() const {
  Camera pinhole = Pinhole(width, height, fx(), fy(), cx(), cy());
  pinhole.camera_id = camera_id;
  return pinhole;
}

Camera Camera::Downscaled(double factor) const {
  Camera scaled = *this;
  scaled.width = static_cast<int>(std::floor(width / factor));
  scaled.height = static_cast<int>(std::floor(height / factor));
  const std::size_t intrinsic_count = SingleFocal(model) ? 3 : 4;
  for (std::size_t i = 0; i < intrinsic_count && i < scaled.params.size(); ++i)
    scaled.params[i] /= factor;
  return scaled;
}

std::string ImageSizeProblem(double width, double height) {
  for (const double side : {width, height})
    if (!(side >= 1 && side <= kMaxImageSide && side == std::floor(side)))
      return "image size " + FormatNumber(width, 12) + "x" + FormatNumber(height, 12) +
             " must be whole numbers in 1.." + std::to_string(kMaxImageSide);
  return {};
}

std::string Camera::Validate() const {
  std::ostringstream problem;
  if (static_cast<int>(params.size()) != CameraModelParamCount(model)) {
    problem << "camera " << camera_id << ": model " << CameraModelName(static_cast<int>(model)).value_or("?")
            << " needs " << CameraModelParamCount(model) << " parameters, got " << params.size();
  } else if (width <= 0 || height <= 0) {
    problem << "camera " << camera_id << ": image size " << width << "x" << height << " must be positive";
  } else if (!(fx() > 0) || !(fy() > 0) || !std::isfinite(fx()) || !std::isfinite(fy())) {
    problem << "camera " << camera_id << ": focal length must be positive and finite";
  } else {
    for (double p : params)
      if (!std::isfinite(p)) {
        problem << "camera " << camera_id << ": non-finite parameter";
        break;
      }
  }
  return problem.str();
}

}  // namespace pugs::io
