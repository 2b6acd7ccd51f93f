// libFuzzer target: the project's .json scene format (restir::loadScene on a .json file, which
// runs loadSceneJson and Scene::validate). The scratch directory holds tests/data/loaders/, so
// "file" entries such as "quad.obj", "tri.gltf" or "composed.json" resolve.
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace restir;
  std::string path = fuzz::writeFile("fuzz_input.json", data, size);
  fuzz::expectSceneOrInputError("loadScene(.json)", [&] {
    Params params;
    return loadScene(path, params);
  });
  return 0;
}
