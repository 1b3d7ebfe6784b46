/// \file view_selection.h
/// \brief Which photo the model sees, chosen deterministically: of all views of a scene, the
/// one whose alpha-mask area is at the 75th percentile (as NeRF2Physics chooses its caption
/// view: large enough to show the object, not an extreme close-up), ties broken by sorted
/// file name; or the view the user names. The background is composited to white and the
/// image sent as PNG.
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

namespace pugs::vlm {

/// \brief The images of INPUT: the file itself, the frames of `transforms.json`, or
/// `images/*.png` (sorted). Throws DataError when there is none or a frame is missing.
std::vector<std::filesystem::path> ListSceneImages(const std::filesystem::path& input);

struct ViewArea {
  std::string name;  ///< File name, the tie-breaker.
  std::size_t mask_area = 0;
};

/// \brief Index into `views` of the view at the `percentile` (0..1) of mask area, ordering
/// by (area, name); the rank is round(percentile * (n - 1)).
std::size_t ChooseViewIndex(const std::vector<ViewArea>& views, double percentile = 0.75);

struct ViewSelectionOptions {
  std::string view;          ///< File name (with or without extension) to use; empty = choose.
  double percentile = 0.75;  ///< Mask-area percentile of the chosen view.
  int max_image_side = 1024; ///< Downscale larger images (longest side); 0 = never.
  bool Check() const;
};

struct PreparedView {
  std::filesystem::path path;   ///< The image file.
  std::string name;             ///< Its file name.
  std::string selection;        ///< How it was chosen, for the provenance.
  std::size_t mask_area = 0;    ///< Pixels with alpha >= 128 (all pixels without alpha).
  int width = 0, height = 0;    ///< Of the image sent.
  std::string png;              ///< The composited image as PNG bytes.
  std::string png_sha256;       ///< SHA-256 of `png`.
};

/// \brief Chooses and prepares the view; throws DataError for unreadable images and
/// OptionError when `options.view` names no image of the scene.
PreparedView PrepareView(const std::filesystem::path& input, const ViewSelectionOptions& options);

}  // namespace pugs::vlm
