// libFuzzer target: the glTF loader (restir::loadGltf, then Scene::validate as loadScene does).
// Each input is written both as fuzz_input.gltf and as fuzz_input.glb, so tinygltf's JSON and
// binary (GLB container) paths both see it.
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace restir;
  for (const char* name : {"fuzz_input.gltf", "fuzz_input.glb"}) {
    std::string path = fuzz::writeFile(name, data, size);
    fuzz::expectSceneOrInputError(name, [&] {
      Scene s = loadGltf(path);
      s.validate();
      return s;
    });
  }
  return 0;
}
