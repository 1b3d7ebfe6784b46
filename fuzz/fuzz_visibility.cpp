// Fuzz target: the visibility.json (pugs.visibility/1) reader of filters/.
#include "fuzz_util.h"
#include "pugs/filters/source_visibility.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  pugs::fuzz::Reset();
  const auto path = pugs::fuzz::WriteScratch(
      "visibility.json", std::string_view(reinterpret_cast<const char*>(data), size));
  pugs::fuzz::Expect([&] {
    const auto v = pugs::filters::ReadSourceVisibility(path);
    // What the reader accepts must validate.
    if (!pugs::filters::ValidateSourceVisibility(v).empty()) std::abort();
  });
  return 0;
}
