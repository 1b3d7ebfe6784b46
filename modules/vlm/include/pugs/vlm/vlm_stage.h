/// \file vlm_stage.h
/// \brief The whole `pugs_vlm` stage as a library call: choose the view, ask the model (or
/// read the cache, a stored answer, or the material table), parse and validate, and build
/// the materials.json document. The app binds its options to VlmOptions and writes the result.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "pugs/vlm/answer_parser.h"
#include "pugs/vlm/chat_client.h"
#include "pugs/vlm/materials.h"
#include "pugs/vlm/view_selection.h"

namespace pugs::vlm {

struct VlmOptions {
  ChatClientOptions client;
  ViewSelectionOptions view;
  ParseOptions parse;
  std::string prompt = "materials_density_v1";  ///< Shipped prompt version or prompt file path.
  std::filesystem::path cache_dir;              ///< Empty: DefaultCacheDir().
  bool use_cache = true;                        ///< Read and write the answer cache.
  bool offline = false;                         ///< Never contact the model; cache only.
  std::filesystem::path response_file;          ///< Use this stored answer instead of a model.
  std::vector<std::string> from_table;          ///< Build from these table materials instead.
  std::optional<double> pure_volume_m3;         ///< Overrides (or supplies) the pure volume.
  int answer_attempts = 2;  ///< Questions asked (seed + 0, + 1, ...) until an answer parses.
  std::filesystem::path save_image;             ///< Also write the image sent (PNG), if set.

  /// \brief True when the stage will contact (or look up answers of) a model.
  bool UsesModel() const { return response_file.empty() && from_table.empty(); }
  bool Check() const;
};

/// \brief Runs the stage on INPUT (a scene folder or an image). Throws DataError (bad or
/// missing data, unreachable endpoint, rejected answers) or OptionError.
MaterialsDocument RunVlmStage(const std::filesystem::path& input, const VlmOptions& options);

/// \brief Writes materials.json atomically.
void WriteMaterialsDocument(const std::filesystem::path& path, const MaterialsDocument& document);

}  // namespace pugs::vlm
