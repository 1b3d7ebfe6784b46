/// \file camera.h
/// \brief Camera intrinsics with COLMAP's camera models and parameter order
/// (colmap/colmap `src/colmap/sensor/models.h`), pixel centres at +0.5 (COLMAP convention).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace pugs::io {

/// \brief COLMAP camera model ids (the values stored in cameras.bin).
enum class CameraModel : int {
  kSimplePinhole = 0,       ///< f, cx, cy
  kPinhole = 1,             ///< fx, fy, cx, cy
  kSimpleRadial = 2,        ///< f, cx, cy, k
  kRadial = 3,              ///< f, cx, cy, k1, k2
  kOpenCv = 4,              ///< fx, fy, cx, cy, k1, k2, p1, p2
  kOpenCvFisheye = 5,       ///< fx, fy, cx, cy, k1, k2, k3, k4
  kFullOpenCv = 6,          ///< fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6
  kFov = 7,                 ///< fx, fy, cx, cy, omega
  kSimpleRadialFisheye = 8, ///< f, cx, cy, k
  kRadialFisheye = 9,       ///< f, cx, cy, k1, k2
  kThinPrismFisheye = 10,   ///< fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, sx1, sy1
};

/// \brief COLMAP's name of a model ("PINHOLE"), or nullopt for an unknown id.
std::optional<std::string> CameraModelName(int model_id);
/// \brief Model id from COLMAP's name, or nullopt.
std::optional<CameraModel> CameraModelFromName(const std::string& name);
/// \brief Number of parameters of a model.
int CameraModelParamCount(CameraModel model);

/// \brief The largest image side, in pixels, that a camera file may give (2^20). Readers check a
/// size with ImageSizeProblem before narrowing it to `int`, so that a size past it is refused,
/// never wrapped (a width of 2^32 + 64 would otherwise read as 64).
inline constexpr int kMaxImageSide = 1 << 20;

/// \brief Empty when `width` x `height` (as a file gives them, before narrowing) are whole
/// numbers in [1, kMaxImageSide]; otherwise the problem.
std::string ImageSizeProblem(double width, double height);

struct Camera {
  std::uint32_t camera_id = 1;
  CameraModel model = CameraModel::kPinhole;
  int width = 0;
  int height = 0;
  std::vector<double> params;  ///< In COLMAP's order for `model`.

  /// \brief A PINHOLE camera.
  static Camera Pinhole(int width, int height, double fx, double fy, double cx, double cy);

  double fx() const;
  double fy() const;
  double cx() const;
  double cy() const;
  /// \brief True for SIMPLE_PINHOLE and PINHOLE, and for distorted models whose
  /// distortion parameters are all zero.
  bool IsPinhole() const;
  /// \brief OpenCV distortion coefficients (k1 k2 p1 p2 [k3 k4 k5 k6]) for models OpenCV's
  /// standard model represents, k1..k4 for OPENCV_FISHEYE; nullopt for the others.
  std::optional<std::vector<double>> OpenCvDistortion() const;
  /// \brief The PINHOLE camera with the same size and focal lengths (the undistortion target).
  Camera PinholePart() const;
  /// \brief The camera for the image resized by 1/factor (intrinsics scaled with COLMAP's
  /// pixel-centre convention: c' = c / factor).
  Camera Downscaled(double factor) const;
  /// \brief Describes problems ("width must be positive") or returns an empty string.
  std::string Validate() const;
};

}  // namespace pugs::io
