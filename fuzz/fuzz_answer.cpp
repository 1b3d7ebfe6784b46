// Fuzz target: the model-answer parser (JSON in prose or code fences, legacy lists, units),
// in memory. It reports rejections in ParseResult, so nothing may throw at all.
#include <cmath>

#include "fuzz_util.h"
#include "pugs/vlm/answer_parser.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  pugs::vlm::ParseResult result;
  try {
    result = pugs::vlm::ParseMaterialsAnswer(text);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz: ParseMaterialsAnswer threw: %s\n", e.what());
    std::abort();
  }
  if (!result.ok) {
    if (result.reason.empty()) std::abort();  // every rejection has a reason
    return 0;
  }
  // An accepted answer holds only finite, ordered ranges.
  for (const auto& m : result.answer.materials) {
    const auto& d = m.density_kg_m3;
    if (!std::isfinite(d.low) || !std::isfinite(d.high) || d.low > d.high) std::abort();
  }
  if (result.answer.pure_volume_m3 && !std::isfinite(*result.answer.pure_volume_m3)) std::abort();
  return 0;
}
