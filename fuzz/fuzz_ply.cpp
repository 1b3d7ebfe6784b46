// Fuzz target: 3DGS PLY reader (ascii, binary little / big endian) and the header lister.
#include "fuzz_util.h"
#include "pugs/io/gaussian_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  pugs::fuzz::Reset();
  const auto path = pugs::fuzz::WriteScratch(
      "in.ply", std::string_view(reinterpret_cast<const char*>(data), size));
  pugs::fuzz::Expect([&] {
    int degree = -1;
    (void)pugs::io::LoadGaussianPly(path, &degree);
  });
  pugs::fuzz::Expect([&] { (void)pugs::io::PlyVertexProperties(path); });
  return 0;
}
