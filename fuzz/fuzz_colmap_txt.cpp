// Fuzz target: COLMAP text model (cameras.txt, images.txt, points3D.txt, separated by
// kFileMarker in one input).
#include "fuzz_util.h"
#include "pugs/io/colmap.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  pugs::fuzz::Reset();
  const auto parts = pugs::fuzz::SplitFiles(data, size, 3);
  pugs::fuzz::WriteScratch("model/cameras.txt", parts[0]);
  pugs::fuzz::WriteScratch("model/images.txt", parts[1]);
  pugs::fuzz::WriteScratch("model/points3D.txt", parts[2]);
  pugs::fuzz::Expect([&] { (void)pugs::io::ReadColmapModelText(pugs::fuzz::ScratchDir() / "model"); });
  return 0;
}
