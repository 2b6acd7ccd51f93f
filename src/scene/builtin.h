// Built-in scenes: each generator reads its `scene.*` keys (prefix removed) from `p`.
#pragma once
#include "scene/scene.h"

namespace restir {

Scene makeCornell(Params& p);

}  // namespace restir
