/// \file encoding.h
/// \brief Small self-contained encodings the VLM stage needs: SHA-256 (cache keys, image
/// hashes) and base64 (image data URLs). Kept here so the module needs no crypto library.
#pragma once

#include <string>
#include <string_view>

namespace pugs::vlm {

/// \brief SHA-256 of `data` as 64 lower-case hex digits.
std::string Sha256Hex(std::string_view data);

/// \brief Standard base64 (RFC 4648, with '=' padding, no line breaks).
std::string Base64Encode(std::string_view data);

}  // namespace pugs::vlm
