// Fuzz target: transforms.json scene loader (Blender and nerfstudio forms), without images
// (require_images = false: the parser, not the image decoder, is under test).
#include "fuzz_util.h"
#include "pugs/io/scene.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  pugs::fuzz::Reset();
  const auto path = pugs::fuzz::WriteScratch(
      "scene/transforms.json", std::string_view(reinterpret_cast<const char*>(data), size));
  pugs::io::SceneLoadOptions options;
  options.require_images = false;
  options.pairing = pugs::io::FramePairing::kFilePath;
  pugs::fuzz::Expect([&] { (void)pugs::io::LoadScene(path, options); });
  return 0;
}
