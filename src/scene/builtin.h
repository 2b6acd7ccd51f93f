// Built-in scenes: each generator reads its `scene.*` keys (prefix removed) from `p`.
#pragma once
#include "scene/scene.h"

namespace restir {

Scene makeCornell(Params& p);
Scene makeCity(Params& p);        // builtin_city.cpp: Night Cityscape (complex, many lights)
Scene makeMess(Params& p);        // builtin_mess.cpp: Colorful Mess (simple, many lights)
Scene makeMonkey(Params& p);      // builtin_monkey.cpp: Suzanne (simple, few lights)
Scene makeAtrium(Params& p);      // builtin_atrium.cpp: Sponza stand-in (complex, few lights)
Scene makeFairground(Params& p);  // builtin_fairground.cpp: amusement park (scaling)

}  // namespace restir
