// Fuzz target: the materials.json (pugs.materials/1) reader.
#include "fuzz_util.h"
#include "pugs/vlm/materials.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  pugs::fuzz::Reset();
  const auto path = pugs::fuzz::WriteScratch(
      "materials.json", std::string_view(reinterpret_cast<const char*>(data), size));
  pugs::fuzz::Expect([&] { (void)pugs::vlm::ReadMaterialsDocument(path); });
  return 0;
}
