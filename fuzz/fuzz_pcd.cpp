// Fuzz target: Gaussian PCD reader (header and body, ascii / binary / binary_compressed).
#include "fuzz_util.h"
#include "pugs/io/gaussian_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  pugs::fuzz::Reset();
  const auto path = pugs::fuzz::WriteScratch(
      "in.pcd", std::string_view(reinterpret_cast<const char*>(data), size));
  pugs::fuzz::Expect([&] { (void)pugs::io::LoadGaussianPcd(path); });
  return 0;
}
