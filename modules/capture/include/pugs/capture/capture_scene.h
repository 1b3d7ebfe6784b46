/// \file capture_scene.h
/// \brief From an undistorted COLMAP reconstruction of a capture (`colmap image_undistorter
/// --output_type COLMAP`: `images/` + `sparse/`) to a pugs scene: object masks as the images'
/// alpha (object.h), metric scale (marker.h, or a known object height), the world moved to the
/// table's frame (origin at the object's foot point, z up out of the table), and `capture.json`.
#pragma once

#include <filesystem>
#include <string>

#include "pugs/capture/marker.h"
#include "pugs/capture/object.h"
#include "pugs/capture/size_scale.h"
#include "pugs/core/options.h"

namespace pugs::capture {

struct CaptureSceneOptions {
  MarkerOptions marker;
  /// Known height of the object above the table, metres (0 = unknown). Used for the scale when
  /// there is no marker; with a marker it is only compared.
  double object_height_m = 0.0;
  /// A language-model answer (materials.json or a raw answer) whose object_size_m gives the
  /// scale when there is neither a marker nor a height; with either it is only compared.
  std::string scale_answer;
  SizeScaleOptions size_scale;
  ObjectOptions object;
  /// Folder of the frames given to COLMAP (to count the unregistered ones); "" = not checked.
  std::string frames_folder;
  double min_registered_fraction = 0.6;  ///< Refuse when fewer of the frames registered.
  int min_registered = 8;                ///< ... or fewer than this many.
  bool Check() const {
    if (!marker.Check() || !object.Check() || !size_scale.Check()) return false;
    PUGS_CHECK_OPTION_GE(object_height_m, 0.0);
    PUGS_CHECK_OPTION_GE(min_registered_fraction, 0.0);
    PUGS_CHECK_OPTION_LE(min_registered_fraction, 1.0);
    PUGS_CHECK_OPTION_GE(min_registered, 2);
    return true;
  }
};

struct CaptureSceneSummary {
  int registered = 0;
  int frames = 0;              ///< 0 when frames_folder was not given.
  std::string scale_source;    ///< "aruco", "known_dimension", "language_model" or "none".
  double metres_per_unit = 1.0;
  std::optional<double> relative_uncertainty;  ///< Of the scale, when the source gives one.
  double hull_height_m = 0.0;  ///< Object height from the visual hull, output units.
  double mean_mask_fraction = 0.0;
};

/// \brief Builds the scene folder `out` (written as a whole, core's WriteFolderAtomically; other
/// files in it are carried over, a subfolder other than images/ and colmap/ is refused): `images/<stem>.png` (RGBA, alpha
/// = mask), `transforms.json` when the scale is metric, `colmap/sparse/0/` (PINHOLE model and
/// sparse points, same frame and units) always, and `capture.json`. Scale sources in order:
/// the marker, the known object height, the answer's object size (size_scale.h). Throws
/// DataError for too few registered frames, a marker not found, no table or object, an answer
/// without an object size, OptionError for bad options.
CaptureSceneSummary BuildCaptureScene(const std::filesystem::path& undistorted, const std::filesystem::path& out,
                                      const CaptureSceneOptions& options);

}  // namespace pugs::capture
