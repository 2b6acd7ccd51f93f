// Scene loaders (OBJ/MTL, glTF/GLB, scene JSON), scene export round trip, and a corpus of bad
// inputs that must each give an InputError naming the file and the line or key.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <unistd.h>

#include "core/error.h"
#include "render/gbuffer.h"
#include "scene/mesh_builder.h"
#include "scene/scene.h"
#include "scene/texel_split.h"
#include "test_files.h"

using namespace restir;
namespace fs = std::filesystem;
using restir::test::data;
using restir::test::tempDir;

namespace {

Scene load(const std::string& path) {
  Params p;
  return loadScene(path, p);
}

bool near(float a, float b, float rel = 1e-6f) {
  return std::fabs(a - b) <= rel * std::max(1.0f, std::max(std::fabs(a), std::fabs(b)));
}

void expectNear(Vec3 a, Vec3 b, float rel = 1e-6f) {
  EXPECT_TRUE(near(a.x, b.x, rel) && near(a.y, b.y, rel) && near(a.z, b.z, rel))
      << "(" << a.x << ", " << a.y << ", " << a.z << ") vs (" << b.x << ", " << b.y << ", " << b.z << ")";
}

void expectEq(Vec3 a, Vec3 b) {
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.y, b.y);
  EXPECT_EQ(a.z, b.z);
}

Vec3 corner(const Scene& s, size_t tri, int k) { return s.positions[s.triangles[tri].v[k]]; }

// Compares two scenes triangle by triangle: geometry within 1e-6 relative, materials exactly,
// textures within 8-bit sRGB quantisation, uvs within 1e-6, cameras exactly.
void expectSameScene(const Scene& a, const Scene& b) {
  ASSERT_EQ(a.triangles.size(), b.triangles.size());
  ASSERT_EQ(a.materials.size(), b.materials.size());
  ASSERT_EQ(a.textures.size(), b.textures.size());
  for (size_t i = 0; i < a.triangles.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      expectNear(corner(a, i, k), corner(b, i, k));
      if (!a.uvs.empty()) {
        ASSERT_FALSE(b.uvs.empty());
        Vec2 ua = a.uvs[a.triangles[i].v[k]], ub = b.uvs[b.triangles[i].v[k]];
        EXPECT_TRUE(near(ua.x, ub.x) && near(ua.y, ub.y));
      }
    }
    EXPECT_EQ(a.triangles[i].material, b.triangles[i].material);
  }
  for (size_t i = 0; i < a.materials.size(); ++i) {
    const Material &ma = a.materials[i], &mb = b.materials[i];
    expectEq(ma.albedo, mb.albedo);
    expectEq(ma.emission, mb.emission);
    EXPECT_EQ(ma.twoSided, mb.twoSided) << ma.name;
    EXPECT_EQ(ma.albedoTexture, mb.albedoTexture);
  }
  for (size_t i = 0; i < a.textures.size(); ++i) {
    const Texture &ta = a.textures[i], &tb = b.textures[i];
    ASSERT_EQ(ta.width, tb.width);
    ASSERT_EQ(ta.height, tb.height);
    for (size_t j = 0; j < ta.texels.size(); ++j)
      for (int c = 0; c < 3; ++c) {
        // One 8-bit sRGB step is at most ~1.3% of a linear value near 1 and ~0.03% absolute near 0.
        float x = ta.texels[j][c], y = tb.texels[j][c];
        EXPECT_NEAR(x, y, 0.005f + 0.02f * std::max(x, y));
      }
  }
  auto sameCamera = [](const Camera& x, const Camera& y) {
    expectEq(x.position, y.position);
    expectEq(x.target, y.target);
    expectEq(x.up, y.up);
    EXPECT_EQ(x.fovYDeg, y.fovYDeg);
    EXPECT_EQ(x.width, y.width);
    EXPECT_EQ(x.height, y.height);
  };
  sameCamera(a.camera, b.camera);
  ASSERT_EQ(a.cameraPath.size(), b.cameraPath.size());
  for (size_t i = 0; i < a.cameraPath.size(); ++i) sameCamera(a.cameraPath[i], b.cameraPath[i]);
}

}  // namespace

// ---------------------------------------------------------------- OBJ

TEST(LoaderObj, MaterialsTexturesAndDefault) {
  Scene s = load(data("loaders/quad.obj"));
  EXPECT_EQ(s.name, "quad");
  ASSERT_EQ(s.triangles.size(), 5u);  // quad (2) + quad (2) + triangle (1)
  ASSERT_EQ(s.materials.size(), 3u);
  const Material& tex = s.materials[0];
  EXPECT_EQ(tex.name, "textured");
  expectEq(tex.albedo, Vec3(0.5f));
  ASSERT_EQ(tex.albedoTexture, 0);
  ASSERT_EQ(s.textures.size(), 1u);
  EXPECT_EQ(s.textures[0].width, 2);
  // Red top-left texel, sRGB 255 -> linear 1.
  EXPECT_NEAR(s.textures[0].texels[0].x, 1.0f, 1e-6f);
  EXPECT_NEAR(s.textures[0].texels[0].z, 0.0f, 1e-6f);
  const Material& lamp = s.materials[1];
  expectEq(lamp.emission, Vec3(4, 3, 2));
  expectEq(lamp.albedo, Vec3(0.1f, 0.2f, 0.3f));
  EXPECT_TRUE(lamp.twoSided);
  // "plain" has no Kd and no map_Kd: grey 0.8.
  expectEq(s.materials[2].albedo, Vec3(0.8f));
  EXPECT_FALSE(s.materials[2].twoSided);
  EXPECT_EQ(s.emissiveTriangleCount(), 2u);
  EXPECT_EQ(s.uvs.size(), s.positions.size());
  // The textured quad's corner at position (1, 1, 0) has uv (1, 1).
  int found = 0;
  for (const Triangle& t : s.triangles)
    for (uint32_t v : t.v)
      if (t.material == 0 && s.positions[v].x == 1 && s.positions[v].y == 1) {
        EXPECT_EQ(s.uvs[v].x, 1.0f);
        EXPECT_EQ(s.uvs[v].y, 1.0f);
        ++found;
      }
  EXPECT_GE(found, 1);
  // Front side (counter-clockwise) is +z.
  Vec3 n = cross(corner(s, 0, 1) - corner(s, 0, 0), corner(s, 0, 2) - corner(s, 0, 0));
  EXPECT_GT(n.z, 0);
}

TEST(LoaderObj, NoMaterialGetsDefaultGreyAndNegativeIndices) {
  Scene s = load(data("loaders/nomtl.obj"));
  ASSERT_EQ(s.triangles.size(), 2u);
  ASSERT_EQ(s.materials.size(), 1u);
  expectEq(s.materials[0].albedo, Vec3(0.8f));
  EXPECT_TRUE(s.uvs.empty());
  EXPECT_EQ(s.triangles[0].v[0], s.triangles[1].v[0]);  // -3 == 1
  EXPECT_TRUE(s.hasCamera);                             // framed by loadScene
}

TEST(LoaderObj, TextureWithoutKdIsWhiteTimesTexture) {
  Scene s = load(data("loaders/texonly.obj"));
  ASSERT_EQ(s.materials.size(), 1u);
  expectEq(s.materials[0].albedo, Vec3(1.0f));
  EXPECT_EQ(s.materials[0].albedoTexture, 0);
}

// ---------------------------------------------------------------- glTF

void checkTriGltf(const Scene& s) {
  // Quad (2 triangles) + emissive triangle; the line primitive is skipped.
  ASSERT_EQ(s.triangles.size(), 3u);
  ASSERT_EQ(s.materials.size(), 2u);
  const Material& m0 = s.materials[0];
  EXPECT_EQ(m0.name, "textured");
  expectEq(m0.albedo, Vec3(0.5f, 0.25f, 1.0f));
  ASSERT_EQ(m0.albedoTexture, 0);
  ASSERT_EQ(s.textures.size(), 1u);
  EXPECT_NEAR(s.textures[0].texels[0].x, 1.0f, 1e-6f);
  EXPECT_NEAR(s.textures[0].texels[1].x, std::pow((128 / 255.0f + 0.055f) / 1.055f, 2.4f), 1e-5f);
  const Material& m1 = s.materials[1];
  expectNear(m1.emission, Vec3(4.0f, 2.0f, 1.0f));
  EXPECT_TRUE(m1.twoSided);
  EXPECT_EQ(s.emissiveTriangleCount(), 1u);
  // Quad node: translate (0,0,-2) * rotate 90 deg about +y * scale 2. Local (1,0,0) -> (0,0,-2) + (0,0,-2).
  expectNear(corner(s, 0, 1), Vec3(0, 0, -4));
  expectNear(corner(s, 0, 2), Vec3(0, 2, -4));
  // Light node is a child of the quad node: world = quad * translate(0,3,0); local (1,0,0) -> (0,6,-4).
  expectNear(corner(s, 2, 0), Vec3(0, 6, -2));
  expectNear(corner(s, 2, 1), Vec3(0, 6, -4));
  // glTF uv (1, 1) at local (1, 0, 0) -> scene uv (1, 0).
  ASSERT_EQ(s.uvs.size(), s.positions.size());
  EXPECT_EQ(s.uvs[s.triangles[0].v[1]].x, 1.0f);
  EXPECT_EQ(s.uvs[s.triangles[0].v[1]].y, 0.0f);
  // Camera: node at (0,1,5), looking down -z.
  EXPECT_TRUE(s.hasCamera);
  expectNear(s.camera.position, Vec3(0, 1, 5));
  expectNear(s.camera.target, Vec3(0, 1, 4));
  expectNear(s.camera.up, Vec3(0, 1, 0));
  EXPECT_NEAR(s.camera.fovYDeg, 0.7f * 180.0f / kPi, 1e-4f);
  EXPECT_EQ(s.camera.width, 720);
  EXPECT_EQ(s.camera.height, 360);
}

TEST(LoaderGltf, EmbeddedBufferTransformsMaterialsCamera) { checkTriGltf(load(data("loaders/tri.gltf"))); }

TEST(LoaderGltf, BinaryGlb) { checkTriGltf(load(data("loaders/tri.glb"))); }

TEST(LoaderGltf, SponzaLikeComposedWithEmitter) {
  Scene g = load(data("sponza_like/sponza_like.gltf"));
  EXPECT_EQ(g.triangles.size(), 2u + 2u + 4u);
  EXPECT_EQ(g.materials.size(), 3u);
  EXPECT_EQ(g.textures.size(), 3u);
  EXPECT_EQ(g.emissiveTriangleCount(), 0u);
  for (const Material& m : g.materials) EXPECT_GE(m.albedoTexture, 0);
  Box b = g.bounds();
  expectNear(b.lo, Vec3(-4.8f, 0.0f, -2.4f));  // 600 * 0.008
  expectNear(b.hi, Vec3(4.8f, 6.4f, 2.4f));

  Scene s = load(data("sponza_like/with_light.json"));
  EXPECT_EQ(s.triangles.size(), 8u + 2u);
  EXPECT_EQ(s.emissiveTriangleCount(), 2u);
  EXPECT_EQ(s.textures.size(), 3u);
  const Material& light = s.materials[s.triangles.back().material];
  expectEq(light.emission, Vec3(20, 18, 16));
  expectNear(corner(s, 8, 0), Vec3(-0.5f, 6.0f, -0.5f));
  expectNear(s.camera.position, Vec3(-4, 2, 0.5f));
}

// ---------------------------------------------------------------- JSON scenes

TEST(LoaderJson, TransformsOverridesAndBuiltins) {
  Scene quad = load(data("loaders/quad.obj"));
  Scene tri = load(data("loaders/nomtl.obj"));
  Params p;
  Scene cornell = loadScene("cornell", p);
  Scene s = load(data("loaders/composed.json"));
  ASSERT_EQ(s.triangles.size(), quad.triangles.size() + tri.triangles.size() + cornell.triangles.size());
  ASSERT_EQ(s.materials.size(), quad.materials.size() + tri.materials.size() + cornell.materials.size());
  // quad: scale 2, rotate 90 deg about z, translate (10,0,0): (1,0,0) -> (10,2,0).
  expectNear(corner(s, 0, 1), Vec3(10, 2, 0));
  // Global emission scale 0.5 on the quad's lamp.
  expectNear(s.materials[1].emission, Vec3(2.0f, 1.5f, 1.0f));
  // nomtl: mirrored in z -> winding flipped; override + emission_scale 3 * global 0.5.
  size_t t1 = quad.triangles.size();
  const Material& over = s.materials[s.triangles[t1].material];
  expectEq(over.albedo, Vec3(0.1f, 0.2f, 0.3f));
  expectNear(over.emission, Vec3(1.5f));
  EXPECT_TRUE(over.twoSided);
  Vec3 n = cross(corner(s, t1, 1) - corner(s, t1, 0), corner(s, t1, 2) - corner(s, t1, 0));
  EXPECT_LT(n.z, 0);  // faced +z; the mirror z -> -z maps that normal to -z
  // cornell translated by (0,0,-10); its camera is inherited (it is the first mesh with one).
  size_t t2 = t1 + tri.triangles.size();
  expectNear(corner(s, t2, 0), corner(cornell, 0, 0) + Vec3(0, 0, -10));
  EXPECT_TRUE(s.hasCamera);
  expectNear(s.camera.position, cornell.camera.position + Vec3(0, 0, -10));
  EXPECT_EQ(s.camera.width, cornell.camera.width);
  // Cornell's light: 17,12,4 * 0.5.
  EXPECT_EQ(s.emissiveTriangleCount(), 2u + 2u + 2u);
}

TEST(LoaderJson, NestedSceneCameraAndCameraPath) {
  Scene inner = load(data("loaders/composed.json"));
  Scene s = load(data("loaders/with_camera.json"));
  ASSERT_EQ(s.triangles.size(), inner.triangles.size());
  expectNear(corner(s, 0, 0), corner(inner, 0, 0) + Vec3(1, 2, 3));
  expectEq(s.camera.position, Vec3(0, 1, 10));
  EXPECT_EQ(s.camera.fovYDeg, 30.0f);
  EXPECT_EQ(s.camera.width, 320);
  EXPECT_EQ(s.camera.height, 200);
  ASSERT_EQ(s.cameraPath.size(), 2u);
  expectEq(s.cameraPath[1].position, Vec3(1, 1, 10));
  EXPECT_EQ(s.cameraPath[1].fovYDeg, 40.0f);
}

TEST(LoaderJson, InheritsGltfCameraMovedByTransform) {
  Scene s = load(data("loaders/inherit_camera.json"));
  expectNear(s.camera.position, Vec3(0, 1, 6));
  EXPECT_EQ(s.camera.width, 720);
}

// ---------------------------------------------------------------- export

TEST(Export, CornellRoundTrip) {
  Params p;
  Scene a = loadScene("cornell", p);
  a.cameraPath = {a.camera, a.camera};
  a.cameraPath[1].position = {0.1f, 0.2f, 3.7f};
  fs::path dir = tempDir("test", "export_cornell", false);
  exportScene(a, dir.string());
  for (const char* f : {"scene.obj", "scene.mtl", "camera.json", "scene.json"}) EXPECT_TRUE(fs::exists(dir / f)) << f;
  for (const auto& e : fs::directory_iterator(dir)) EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos);
  Scene b = load((dir / "scene.json").string());
  expectSameScene(a, b);
  EXPECT_EQ(b.emissiveTriangleCount(), a.emissiveTriangleCount());
  // Exported again, the files are identical (the export is a fixed point).
  fs::path dir2 = tempDir("test", "export_cornell2", false);
  exportScene(b, dir2.string());
  auto slurp = [](const fs::path& f) {
    std::ifstream in(f);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  };
  EXPECT_EQ(slurp(dir / "scene.obj").substr(slurp(dir / "scene.obj").find('\n')),
            slurp(dir2 / "scene.obj").substr(slurp(dir2 / "scene.obj").find('\n')));
  EXPECT_EQ(slurp(dir / "camera.json"), slurp(dir2 / "camera.json"));
  fs::remove_all(dir);
  fs::remove_all(dir2);
}

TEST(Export, TexturedTwoSidedAwkwardNamesRoundTrip) {
  Scene a;
  uint32_t m0 = addMaterial(a, "has space", {0.25f, 0.5f, 0.75f});
  uint32_t m1 = addMaterial(a, "has space", {0.1f, 0.1f, 0.1f}, {1.0f / 3.0f, 2.5f, 1e-7f}, true);
  uint32_t m2 = addMaterial(a, "", {0.3f, 0.3f, 0.3f});
  a.materials[m2].twoSided = true;
  Texture t;
  t.source = "synthetic";
  t.width = 3;
  t.height = 2;
  for (int i = 0; i < 6; ++i) t.texels.push_back({float(i) / 5.0f, 0.5f, std::pow(float(i) / 6.0f, 2.2f)});
  a.textures.push_back(t);
  a.materials[m0].albedoTexture = 0;
  a.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0.123456789f, -7e-8f, 3e7f}};
  a.uvs = {{0, 0}, {1, 0}, {1, 1}, {0, 1}, {0.3333333f, -2.5f}};
  a.triangles = {{{0, 1, 2}, m0}, {{0, 2, 3}, m1}, {{1, 2, 4}, m0}, {{4, 3, 0}, m2}};
  a.camera.position = {0.1f, 0.2f, 5.3f};
  a.camera.fovYDeg = 33.3f;
  a.hasCamera = true;
  a.source = "test";
  fs::path dir = tempDir("test", "export_textured", false);
  exportScene(a, dir.string());
  EXPECT_TRUE(fs::exists(dir / "texture_0.png"));
  Scene b = load((dir / "scene.json").string());
  expectSameScene(a, b);
  EXPECT_NE(b.materials[0].name, b.materials[1].name);
  fs::remove_all(dir);
}

TEST(Export, CannotCreateDirectory) {
  EXPECT_THROW(exportScene(Scene(), "/proc/restir_cannot_write_here"), InputError);
}

// ---------------------------------------------------------------- bad inputs

struct BadCase {
  const char* file;                   // under tests/data/bad/
  std::vector<std::string> contains;  // substrings the message must have (besides the file name)
};

class BadInput : public ::testing::TestWithParam<BadCase> {};

TEST_P(BadInput, ThrowsInputErrorNamingFileAndPlace) {
  const BadCase& c = GetParam();
  std::string path = data(std::string("bad/") + c.file);
  try {
    Scene s = load(path);
    FAIL() << c.file << ": loaded without an error (" << s.triangles.size() << " triangles)";
  } catch (const InputError& e) {
    std::string msg = e.what();
    EXPECT_NE(msg.find(fs::path(c.file).filename().string()), std::string::npos) << msg;
    if (std::getenv("RESTIR_PRINT_ERRORS")) std::printf("%s\n---\n", msg.c_str());
    for (const std::string& sub : c.contains)
      EXPECT_NE(msg.find(sub), std::string::npos) << "'" << sub << "' not in: " << msg;
  } catch (const std::exception& e) {
    FAIL() << c.file << ": threw a non-InputError: " << e.what();
  }
}

INSTANTIATE_TEST_SUITE_P(
    Corpus, BadInput,
    ::testing::Values(
        BadCase{"obj_truncated.obj", {":4:", "corners"}}, BadCase{"obj_garbled.obj", {":2:", "'zz' is not a number"}},
        BadCase{"obj_nan.obj", {":3:", "not finite"}}, BadCase{"obj_inf.obj", {":3:", "not finite"}},
        BadCase{"obj_index_range.obj", {":5:", "vertex 9"}},
        BadCase{"obj_uv_range.obj", {":5:", "texture coordinate 2"}}, BadCase{"obj_zero_index.obj", {":4:", "index 0"}},
        BadCase{"obj_missing_mtl.obj", {":1:", "not_there.mtl"}}, BadCase{"obj_unknown_material.obj", {":5:", "ghost"}},
        BadCase{"obj_mtl_garbled.obj", {"mtl_garbled.mtl:3:", "abc"}},
        BadCase{"obj_mtl_truncated.obj", {"mtl_truncated.mtl:3:", "Ke"}},
        BadCase{"obj_negative_emission.obj", {"mtl_negative.mtl:3:", "negative"}},
        BadCase{"obj_missing_texture.obj", {"mtl_missing_texture.mtl:3:", "no_such_texture.png"}},
        BadCase{"obj_bad_texture.obj", {"mtl_bad_texture.mtl:2:", "not_an_image.png"}},
        BadCase{"obj_binary.obj", {":3:", "garbled"}}, BadCase{"obj_empty.obj", {"no faces"}},
        BadCase{"gltf_truncated.gltf", {}}, BadCase{"gltf_garbled.gltf", {}},
        BadCase{"gltf_accessor_range.gltf", {"mesh 0", "accessor 2"}},
        BadCase{"gltf_index_range.gltf", {"mesh 0 ('broken')", "accessor 1", "= 7"}},
        BadCase{"gltf_nan.gltf", {"nan_mesh", "not finite"}},
        BadCase{"gltf_negative_emission.gltf", {"material 1 ('lamp')", "negative emission"}},
        BadCase{"gltf_missing_texture.gltf", {"no_such_texture.png"}}, BadCase{"glb_truncated.glb", {}},
        BadCase{"gltf_anim_cubic.gltf", {"animation 0 channel 0", "CUBICSPLINE"}},
        BadCase{"gltf_ext_required.gltf", {"requires the extension EXT_made_up_required"}},
        BadCase{"gltf_quantized_undeclared.gltf", {"POSITION must be float", "KHR_mesh_quantization"}},
        BadCase{"gltf_bad_base_image.gltf", {"image 1", "cannot be decoded"}},
        BadCase{"gltf_anim_nested.gltf", {"node 2", "nested animated nodes"}}, BadCase{"glb_garbled.glb", {}},
        BadCase{"glb_draco_corrupt.glb",
                {"meshes[0].primitives[0] (KHR_draco_mesh_compression)", "the data does not decode"}},
        BadCase{"glb_meshopt_corrupt.glb",
                {"bufferViews[1] (EXT_meshopt_compression)", "the data does not decode (meshoptimizer error"}},
        BadCase{"glb_meshopt_range.glb", {"bufferViews[2] (EXT_meshopt_compression)", "run past buffer 0"}},
        BadCase{"gltf_emissive_too_fine.gltf", {"mesh 1 primitive 0", "emissiveTexture (2x2)", "cross more than"}},
        BadCase{"fuzz_glb_image_view_range.glb", {"image 0", "buffer view 4", "runs past its buffer of 174 bytes"}},
        BadCase{"json_truncated.json", {":4:1:", "syntax error"}},
        BadCase{"json_garbled.json", {":3:28:", "syntax error"}},
        BadCase{"json_missing_include.json", {"meshes[1].file", "does_not_exist.obj"}},
        BadCase{"json_self_include.json", {"meshes[0].file", "cyclic include"}},
        BadCase{"json_cycle_a.json", {"json_cycle_b.json", "meshes[1].file", "cyclic include"}},
        BadCase{"json_unknown_key.json", {"unknown key 'colour' in meshes[1].material"}},
        BadCase{"json_unknown_top_key.json", {"unknown key 'lights' at the top level"}},
        BadCase{"json_wrong_type.json", {"meshes[0].transform.scale", "got string"}},
        BadCase{"json_wrong_type_camera.json", {"camera.width", "integer"}},
        BadCase{"json_negative_emission.json", {"meshes[0].material.emission[1]", "out of range"}},
        BadCase{"json_nonfinite.json", {"meshes[0].transform.translate[1]", "not finite"}},
        BadCase{"json_bad_nested.json", {"obj_nan.obj:3:", "meshes[0].file"}},
        BadCase{"json_no_meshes.json", {"'meshes'"}},
        BadCase{"json_unknown_builtin.json", {"meshes[0].builtin", "no_such_scene", "cornell"}}),
    [](const ::testing::TestParamInfo<BadCase>& info) {
      std::string n = info.param.file;
      for (char& c : n)
        if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
      return n;
    });

TEST(BadInputMisc, MissingFilesAndUnknownFormats) {
  EXPECT_THROW(loadObj(data("bad/nope.obj")), InputError);
  EXPECT_THROW(loadGltf(data("bad/nope.gltf")), InputError);
  Params p;
  EXPECT_THROW(loadSceneJson(data("bad/nope.json"), p), InputError);
  try {
    loadObj(data("bad/nope.obj"));
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("nope.obj"), std::string::npos);
  }
}

// KHR_mesh_quantization: normalized SHORT positions (32767 = 1) under a node scale of 2, and
// normalized UNSIGNED_BYTE texture coordinates (255 = 1; v flipped to the scene's v up).
TEST(Gltf, QuantizedAttributes) {
  Scene s = loadGltf(data("loaders/quantized.gltf"));
  ASSERT_EQ(s.positions.size(), 4u);
  const Vec3 want[4] = {{0, 0, 0}, {2, 0, 0}, {2, 2, 0}, {0, 2, 0}};
  for (int i = 0; i < 4; ++i)
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(s.positions[size_t(i)][c], want[i][c], 1e-6f) << i;
  ASSERT_EQ(s.uvs.size(), 4u);
  EXPECT_NEAR(s.uvs[1].x, 1.0f, 1e-6f);
  EXPECT_NEAR(s.uvs[1].y, 0.0f, 1e-6f);  // glTF v = 1
  EXPECT_NEAR(s.uvs[3].y, 1.0f, 1e-6f);  // glTF v = 0
}

// KHR_draco_mesh_compression and EXT_meshopt_compression (files made by glTF-Transform from
// loaders/ico.glb, tests/data/make_compressed.sh): every triangle of the compressed file is a
// triangle of the original, vertex for vertex, its texture coordinates and its material the
// same, within the encoders' quantization: 14 bits over the largest extent (6), so at most
// 6 / (2^14 - 1) per coordinate, sqrt(3) times that per point; coordinates 12 bits over [0, 1].
TEST(Gltf, DracoAndMeshoptDecodeToTheUncompressedMesh) {
  const Scene original = loadGltf(data("loaders/ico.glb"));
  const float tol = 6.0f / 16383.0f * std::sqrt(3.0f), uvTol = std::sqrt(2.0f) / 4095.0f;
  for (const char* file : {"loaders/ico_draco.glb", "loaders/ico_meshopt.glb"}) {
    SCOPED_TRACE(file);
    const Scene s = loadGltf(data(file));
    ASSERT_EQ(s.triangles.size(), original.triangles.size());
    ASSERT_EQ(s.emissiveTriangleCount(), original.emissiveTriangleCount());
    ASSERT_EQ(s.uvs.empty(), original.uvs.empty());
    for (const Triangle& t : s.triangles) {
      // The original triangle with the nearest centroid.
      auto centroid = [](const Scene& sc, const Triangle& tr) {
        return (sc.positions[tr.v[0]] + sc.positions[tr.v[1]] + sc.positions[tr.v[2]]) * (1.0f / 3.0f);
      };
      const Vec3 c = centroid(s, t);
      const Triangle* best = nullptr;
      float bestD = 1e30f;
      for (const Triangle& o : original.triangles)
        if (float d = length(centroid(original, o) - c); d < bestD) bestD = d, best = &o;
      ASSERT_LT(bestD, tol);
      EXPECT_EQ(s.materials[t.material].emission[0] > 0, original.materials[best->material].emission[0] > 0);
      // Its corners, in the same order up to rotation (the winding kept).
      int shift = -1;
      for (int k = 0; k < 3 && shift < 0; ++k)
        if (length(s.positions[t.v[0]] - original.positions[best->v[k]]) < tol) shift = k;
      ASSERT_GE(shift, 0);
      for (int i = 0; i < 3; ++i) {
        const uint32_t a = t.v[i], b = best->v[(i + shift) % 3];
        EXPECT_LT(length(s.positions[a] - original.positions[b]), tol);
        if (!s.uvs.empty()) {
          EXPECT_LT(std::hypot(s.uvs[a].x - original.uvs[b].x, s.uvs[a].y - original.uvs[b].y), uvTol) << i;
        }
      }
    }
  }
}

// A Draco model as a registry package publishes it (@pmndrs/assets' Suzanne, glTF-Transform's
// Draco encoding) against its meshopt re-encoding: the same 14,842 triangles, corner for corner,
// within the two encodings' quantization (14 bits over the model's largest extent each, so twice
// extent / (2^14 - 1) per coordinate, sqrt(3) times that per point). Sampled: every 7th triangle.
TEST(Gltf, RegistryDracoModelMatchesItsMeshoptEncoding) {
  const Scene draco = loadGltf(data("loaders/pmndrs_suzi.glb"));
  const Scene meshopt = loadGltf(data("loaders/pmndrs_suzi_meshopt.glb"));
  ASSERT_EQ(draco.triangles.size(), 14842u);
  ASSERT_EQ(meshopt.triangles.size(), draco.triangles.size());
  const Vec3 d = draco.bounds().diagonal();
  const float extent = std::max(d.x, std::max(d.y, d.z));
  ASSERT_GT(extent, 0.5f);
  const float tol = 2.0f * extent / 16383.0f * std::sqrt(3.0f);
  auto centroid = [](const Scene& sc, const Triangle& tr) {
    return (sc.positions[tr.v[0]] + sc.positions[tr.v[1]] + sc.positions[tr.v[2]]) * (1.0f / 3.0f);
  };
  for (size_t i = 0; i < meshopt.triangles.size(); i += 7) {
    const Triangle& t = meshopt.triangles[i];
    const Vec3 c = centroid(meshopt, t);
    float best = 1e30f;
    const Triangle* match = nullptr;
    for (const Triangle& o : draco.triangles)
      if (float dist = length(centroid(draco, o) - c); dist < best) best = dist, match = &o;
    ASSERT_LT(best, tol) << "triangle " << i;
    for (int k = 0; k < 3; ++k) {
      float nearest = 1e30f;
      for (int m = 0; m < 3; ++m)
        nearest = std::min(nearest, length(meshopt.positions[t.v[k]] - draco.positions[match->v[m]]));
      EXPECT_LT(nearest, tol) << "triangle " << i << " corner " << k;
    }
  }
}

// Sparse accessors: a base buffer view with one element replaced, and no buffer view (zeros)
// with every element given.
TEST(Gltf, SparseAccessors) {
  Scene s = loadGltf(data("loaders/sparse.gltf"));
  ASSERT_EQ(s.positions.size(), 6u);
  const Vec3 want[6] = {{0, 0, 0}, {3, 0, 0}, {0, 1, 0}, {0, 0, 5}, {1, 0, 5}, {0, 1, 5}};
  for (int i = 0; i < 6; ++i)
    for (int c = 0; c < 3; ++c) EXPECT_EQ(s.positions[size_t(i)][c], want[i][c]) << i;
}

// KHR_texture_transform: the base colour texture is looked up at T(offset) R(rotation) S(scale)
// of its TEXCOORD_1 coordinate, computed here from the extension's GLSL (column-major mat3).
TEST(Gltf, TextureTransformAndTexCoordSet) {
  Scene s = loadGltf(data("loaders/texture_transform.gltf"));
  ASSERT_EQ(s.materials.size(), 1u);
  const Material& m = s.materials[0];
  ASSERT_TRUE(m.hasUvTransform);
  ASSERT_GE(m.albedoTexture, 0);
  ASSERT_EQ(s.textures.size(), 1u) << "only the base colour image is decoded";
  // TEXCOORD_1, not the decoy TEXCOORD_0 (all 0.5): vertex 1 is glTF (1, 1), scene (1, 0).
  EXPECT_EQ(s.uvs[1].x, 1.0f);
  EXPECT_EQ(s.uvs[1].y, 0.0f);
  const double r = 0.3, ox = 0.25, oy = 0.5, sx = 4, sy = 2;
  // Column-major mat3s as in the extension: translation * rotation * scale.
  const double T[9] = {1, 0, 0, 0, 1, 0, ox, oy, 1};
  const double R[9] = {std::cos(r), std::sin(r), 0, -std::sin(r), std::cos(r), 0, 0, 0, 1};
  const double S[9] = {sx, 0, 0, 0, sy, 0, 0, 0, 1};
  auto mul = [](const double* a, const double* b, double* o) {
    for (int c = 0; c < 3; ++c)
      for (int rr = 0; rr < 3; ++rr) {
        double v = 0;
        for (int k = 0; k < 3; ++k) v += a[k * 3 + rr] * b[c * 3 + k];
        o[c * 3 + rr] = v;
      }
  };
  double TR[9], M[9];
  mul(T, R, TR);
  mul(TR, S, M);
  for (const Vec2 g : {Vec2{0, 0}, Vec2{1, 0}, Vec2{0.3f, 0.7f}, Vec2{1, 1}}) {
    const double gx = M[0] * g.x + M[3] * g.y + M[6], gy = M[1] * g.x + M[4] * g.y + M[7];
    const Vec2 got = m.textureUv(Vec2{g.x, 1 - g.y});  // the scene's uv of glTF g
    EXPECT_NEAR(got.x, gx, 1e-5) << g.x << "," << g.y;
    EXPECT_NEAR(got.y, 1 - gy, 1e-5) << g.x << "," << g.y;
  }
  // The shading point's albedo comes from the transformed coordinate.
  const Triangle& t = s.triangles[0];
  const float bu = 0.3f, bv = 0.2f;
  const Vec2 t0 = s.uvs[t.v[0]], t1 = s.uvs[t.v[1]], t2 = s.uvs[t.v[2]];
  const Vec2 uv{t0.x + (t1.x - t0.x) * bu + (t2.x - t0.x) * bv, t0.y + (t1.y - t0.y) * bu + (t2.y - t0.y) * bv};
  const SurfacePoint sp = surfaceAt(s, 0, bu, bv, Vec3(0.5f, 0.5f, 2), Vec3(0, 0, -1), 2.0f, nullptr);
  const Vec3 want = m.albedo * s.textures[0].lookup(m.textureUv(uv));
  for (int c = 0; c < 3; ++c) EXPECT_EQ(sp.albedo[c], want[c]);
}

// The texel split of emissive triangles (scene/texel_split.h): for random triangles in texel
// space, the pieces cover the triangle (their areas sum to its area), each lies in its texel,
// and each keeps the triangle's winding.
TEST(Gltf, TexelSplitCoversTheTriangleTexelByTexel) {
  uint64_t state = 12345;
  auto rnd = [&] {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return double(state >> 11) * (1.0 / 9007199254740992.0);
  };
  std::vector<TexelPiece> pieces;
  for (int trial = 0; trial < 200; ++trial) {
    std::array<std::array<double, 2>, 3> t;
    for (auto& c : t) c = {rnd() * 12 - 6, rnd() * 12 - 6};
    ASSERT_TRUE(splitAlongTexels(t, 1 << 20, pieces));
    auto at = [&](const Bary& b) {
      return std::array<double, 2>{t[0][0] + (t[1][0] - t[0][0]) * b[0] + (t[2][0] - t[0][0]) * b[1],
                                   t[0][1] + (t[1][1] - t[0][1]) * b[0] + (t[2][1] - t[0][1]) * b[1]};
    };
    auto area2 = [](std::array<double, 2> a, std::array<double, 2> b, std::array<double, 2> c) {
      return (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
    };
    const double whole = area2(t[0], t[1], t[2]);
    double sum = 0;
    for (const TexelPiece& p : pieces) {
      const auto a = at(p.corners[0]), b = at(p.corners[1]), c = at(p.corners[2]);
      const double piece = area2(a, b, c);
      EXPECT_GT(piece * whole, 0) << "trial " << trial << ": a piece is flipped";
      sum += piece;
      for (const auto& q : {a, b, c}) {
        EXPECT_GE(q[0], double(p.texelX) - 1e-9);
        EXPECT_LE(q[0], double(p.texelX + 1) + 1e-9);
        EXPECT_GE(q[1], double(p.texelY) - 1e-9);
        EXPECT_LE(q[1], double(p.texelY + 1) + 1e-9);
      }
    }
    EXPECT_NEAR(sum, whole, 1e-9 * std::fabs(whole) + 1e-12) << "trial " << trial;
  }
  // Too many texels is refused, not attempted.
  EXPECT_FALSE(splitAlongTexels({{{0, 0}, {5000, 0}, {0, 5000}}}, 1000, pieces));
}
