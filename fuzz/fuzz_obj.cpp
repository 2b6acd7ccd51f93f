// libFuzzer target: the OBJ loader (restir::loadObj, then Scene::validate as loadScene does).
// The input is an OBJ file, optionally followed by a line "#--mtl--" and a material library:
// that part is written to fuzz_input.mtl (seeds say "mtllib fuzz_input.mtl"), so the MTL parser
// is fuzzed too. The scratch directory holds tests/data/loaders/ (quad.mtl, checker.png, ...).
#include <cstring>

#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace restir;
  static const char kMarker[] = "#--mtl--\n";
  const size_t markerLen = sizeof kMarker - 1;
  size_t objSize = size;
  for (size_t i = 0; i + markerLen <= size; ++i)
    if (std::memcmp(data + i, kMarker, markerLen) == 0) {
      objSize = i;
      break;
    }
  std::string path = fuzz::writeFile("fuzz_input.obj", data, objSize);
  if (objSize < size)
    fuzz::writeFile("fuzz_input.mtl", data + objSize + markerLen, size - objSize - markerLen);
  else
    fuzz::removeFile("fuzz_input.mtl");
  fuzz::expectSceneOrInputError("loadObj", [&] {
    Scene s = loadObj(path);
    s.validate();
    return s;
  });
  return 0;
}
