// Fuzz target: the mask folder reader (masks.json, one image's index.json, its first PNG,
// separated by kFileMarker). The image folder is always "v" (the seeds use it).
#include "fuzz_util.h"
#include "pugs/masks/mask_set.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  pugs::fuzz::Reset();
  const auto parts = pugs::fuzz::SplitFiles(data, size, 3);
  pugs::fuzz::WriteScratch("masks/masks.json", parts[0]);
  pugs::fuzz::WriteScratch("masks/v/index.json", parts[1]);
  pugs::fuzz::WriteScratch("masks/v/000.png", parts[2]);
  pugs::fuzz::Expect([&] { (void)pugs::masks::ReadMaskSets(pugs::fuzz::ScratchDir() / "masks"); });
  return 0;
}
