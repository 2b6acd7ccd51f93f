// Each study scene's camera sees lit geometry: rendered through the CLI at a small size, the
// run JSON reports the emitters the scene claims, no NaN, and a mean radiance in a sane range
// with a good share of lit pixels.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "render/image_io.h"

namespace fs = std::filesystem;

namespace {
struct Case {
  std::string scene, sets;
  size_t emitters;
};
}  // namespace

TEST(SceneRenders, CamerasSeeLitGeometry) {
  const std::vector<Case> cases = {{"city", "", 24000},
                                   {"mess", "", 6000},
                                   {"monkey", "", 6},
                                   {"atrium", "", 12},
                                   {"fairground", "", 10000},
                                   {"cornell", "", 2},
                                   {"mess", "--set scene.emitters=777", 777}};
  fs::path d = fs::temp_directory_path() / ("restir_scene_renders_" + std::to_string(::getpid()));
  fs::create_directories(d);
  for (const Case& c : cases) {
    std::string out = (d / (c.scene + ".exr")).string();
    std::string cmd = std::string(RESTIR_BINARY) + " reference " + c.scene + " " + c.sets +
                      " --width 64 --height 36 --spp 16 --quiet --out " + out + " 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    std::ifstream f(d / (c.scene + ".json"));
    nlohmann::json j = nlohmann::json::parse(f);
    EXPECT_EQ(j["emitters"].get<size_t>(), c.emitters) << c.scene;
    EXPECT_EQ(j["nan_count"].get<size_t>(), 0u) << c.scene;
    restir::Image img = restir::readExr(out);
    double sum = 0;
    size_t lit = 0;
    for (const auto& p : img.pixels) {
      double l = 0.2126 * p.x + 0.7152 * p.y + 0.0722 * p.z;
      sum += l;
      lit += l > 1e-3 ? 1 : 0;
    }
    double mean = sum / double(img.pixels.size()), litFraction = double(lit) / double(img.pixels.size());
    std::printf("[scene] %-10s mean luminance %.4f, lit pixels %.0f%%\n", c.scene.c_str(), mean, 100 * litFraction);
    EXPECT_GT(mean, 1e-3) << c.scene;
    EXPECT_LT(mean, 100.0) << c.scene;
    EXPECT_GT(litFraction, 0.2) << c.scene;
  }
  fs::remove_all(d);
}
