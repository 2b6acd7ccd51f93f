#include "scene/builtin.h"

#include <functional>
#include <utility>

namespace restir {

namespace {
using Generator = Scene (*)(Params&);
const std::vector<std::pair<std::string, Generator>>& registry() {
  static const std::vector<std::pair<std::string, Generator>> r = {
      {"cornell", makeCornell}, {"city", makeCity},     {"mess", makeMess},
      {"monkey", makeMonkey},   {"atrium", makeAtrium}, {"fairground", makeFairground},
  };
  return r;
}
}  // namespace

bool makeBuiltinScene(const std::string& name, Params& p, Scene& out) {
  for (const auto& [n, gen] : registry())
    if (n == name) {
      out = gen(p);
      out.name = name;
      out.source = "builtin:" + name;
      out.hasCamera = true;
      return true;
    }
  return false;
}

std::vector<std::string> builtinSceneNames() {
  std::vector<std::string> names;
  for (const auto& e : registry()) names.push_back(e.first);
  return names;
}

}  // namespace restir
