// Fuzz target: COLMAP binary model (cameras.bin, images.bin, points3D.bin, separated by
// kFileMarker in one input, so cross-file checks such as dangling camera ids are reached).
#include "fuzz_util.h"
#include "pugs/io/colmap.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  pugs::fuzz::Reset();
  const auto parts = pugs::fuzz::SplitFiles(data, size, 3);
  pugs::fuzz::WriteScratch("model/cameras.bin", parts[0]);
  pugs::fuzz::WriteScratch("model/images.bin", parts[1]);
  pugs::fuzz::WriteScratch("model/points3D.bin", parts[2]);
  pugs::fuzz::Expect([&] { (void)pugs::io::ReadColmapModelBinary(pugs::fuzz::ScratchDir() / "model"); });
  return 0;
}
