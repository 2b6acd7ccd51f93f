// restirlab._core: the Python bindings (nanobind) of the renderer. Thin: every call goes to the
// code `restir` runs (cli/session.h, cli/renderer.h), so an API render is the CLI's render.
// python/restirlab/__init__.py wraps these in the documented API.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>

#include "cli/renderer.h"
#include "core/error.h"
#include "estimators/estimators.h"
#include "render/image_io.h"
#include "render/parallel.h"
#include "scene/builtin.h"
#include "simd/targets.h"

namespace nb = nanobind;
using namespace nb::literals;
using namespace restir;

namespace {

using Array3 = std::array<float, 3>;
Array3 toArray(Vec3 v) { return {v.x, v.y, v.z}; }
Vec3 toVec(const Array3& a) { return {a[0], a[1], a[2]}; }

using ImageArray = nb::ndarray<nb::numpy, float, nb::shape<-1, -1, 3>>;

/// The accumulated image for display: 8-bit sRGB after `exposure` stops, through a table of
/// 4096 steps over [0, 1] (the PNG previews' encoding at each step; a viewer's preview, not an
/// output file). Returns new[]'d bytes (the caller wraps them with the GIL held).
uint8_t* toDisplay(const Image& img, float exposure) {
  static const std::array<uint8_t, 4097> table = [] {
    std::array<uint8_t, 4097> t{};
    for (size_t i = 0; i <= 4096; ++i) t[i] = srgb8(float(i) / 4096.0f);
    return t;
  }();
  const float scale = std::exp2(exposure) * 4096.0f;
  auto* data = new uint8_t[img.pixels.size() * 3];
  parallelFor(tbb::blocked_range<size_t>(0, img.pixels.size(), 4096), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t i = r.begin(); i < r.end(); ++i)
      for (int c = 0; c < 3; ++c) {
        const float v = img.pixels[i][c] * scale;
        data[3 * i + size_t(c)] = table[std::isfinite(v) ? size_t(std::clamp(v + 0.5f, 0.0f, 4096.0f)) : 0];
      }
  });
  return data;
}

/// A (height, width, 3) numpy array owning `data` (new[]'d; the GIL held).
template <typename T>
nb::ndarray<nb::numpy, T, nb::shape<-1, -1, 3>> owned(T* data, int width, int height) {
  nb::capsule owner(data, [](void* p) noexcept { delete[] static_cast<T*>(p); });
  return nb::ndarray<nb::numpy, T, nb::shape<-1, -1, 3>>(data, {size_t(height), size_t(width), 3}, owner);
}

/// A (height, width, 3) float32 array holding a copy of `pixels`.
ImageArray toNumpy(const std::vector<Vec3>& pixels, int width, int height) {
  auto* data = new float[pixels.size() * 3];
  for (size_t i = 0; i < pixels.size(); ++i) {
    data[3 * i] = pixels[i].x;
    data[3 * i + 1] = pixels[i].y;
    data[3 * i + 2] = pixels[i].z;
  }
  return owned(data, width, height);
}

/// What every session of the API is made with (the CLI's common options).
CommonOptions common(const std::shared_ptr<const LoadedScene>& scene, const std::vector<std::string>& sets, int width,
                     int height, uint64_t seed, double fps, const std::string& aov) {
  CommonOptions c;
  c.scene = scene->scene.source;
  c.width = width;
  c.height = height;
  c.seed = seed;
  c.sets = sets;
  c.fps = fps;
  c.aov = aov;
  c.quiet = true;
  return c;
}

/// A Renderer, plus the camera the caller set (none: the scene's camera of each frame).
struct PyRenderer {
  Renderer renderer;
  std::optional<Camera> camera;

  PyRenderer(const std::shared_ptr<const LoadedScene>& scene, const std::string& method,
             const std::vector<std::string>& sets, int spp, uint64_t seed, int width, int height, double fps,
             const std::string& aov)
      : renderer(common(scene, sets, width, height, seed, fps, aov), method, spp, {"restirlab"}, scene) {
    renderer.keepFrameImage(true);
  }
};

nb::dict reportDict(const FrameReport& r) {
  nb::dict stages;  // the run JSON's stage names (StageTimes::toJson)
  const nlohmann::json times = r.stages.toJson();
  for (const auto& [name, ms] : times.items()) stages[name.c_str()] = ms.get<double>();
  nb::dict d;
  d["frame"] = r.frame + 1;
  d["ms"] = r.ms;
  d["stages"] = stages;
  d["accumulated"] = r.film.count();
  return d;
}

}  // namespace

NB_MODULE(_core, m) {
  m.doc() = "ReSTIR Lab renderer bindings (see restirlab)";
  nb::exception<InputError>(m, "InputError", PyExc_ValueError);
  simd::pinFromEnvironment();
  setThreadCount(0);

  m.def("methods", &estimatorNames, "The method names of --method.");
  m.def("builtin_scenes", &builtinSceneNames, "The built-in scene names.");
  m.def("simd_target", &simd::currentTarget, "The instruction set the SIMD kernels run with.");
  m.def("set_threads", &setThreadCount, "threads"_a, "Worker threads (0: all cores); images do not depend on it.");
  m.attr("version") = RESTIR_VERSION;

  nb::class_<Camera>(m, "Camera")
      .def(nb::init<>())
      .def_prop_rw(
          "position", [](const Camera& c) { return toArray(c.position); },
          [](Camera& c, const Array3& v) { c.position = toVec(v); })
      .def_prop_rw(
          "target", [](const Camera& c) { return toArray(c.target); },
          [](Camera& c, const Array3& v) { c.target = toVec(v); })
      .def_prop_rw(
          "up", [](const Camera& c) { return toArray(c.up); }, [](Camera& c, const Array3& v) { c.up = toVec(v); })
      .def_rw("fov", &Camera::fovYDeg, "vertical field of view in degrees")
      .def_ro("width", &Camera::width)
      .def_ro("height", &Camera::height);

  nb::class_<LoadedScene>(m, "LoadedScene")
      .def_prop_ro("name", [](const LoadedScene& s) { return s.scene.name; })
      .def_prop_ro("source", [](const LoadedScene& s) { return s.scene.source; })
      .def_prop_ro("triangles", [](const LoadedScene& s) { return s.scene.triangles.size(); })
      .def_prop_ro("animated", [](const LoadedScene& s) { return s.scene.animated(); })
      .def_prop_ro("camera", [](const LoadedScene& s) { return s.scene.camera; })
      .def_ro("load_ms", &LoadedScene::loadMs);
  m.def("load_scene", &loadSceneOnce, "scene"_a, "sets"_a, nb::call_guard<nb::gil_scoped_release>(),
        "Loads a built-in name, a file or JSON text with scene.* KEY=VALUE entries.");

  nb::class_<PyRenderer>(m, "Renderer")
      .def(nb::init<const std::shared_ptr<const LoadedScene>&, const std::string&, const std::vector<std::string>&, int,
                    uint64_t, int, int, double, const std::string&>(),
           "scene"_a, "method"_a, "sets"_a, "spp"_a, "seed"_a, "width"_a, "height"_a, "fps"_a, "aov"_a,
           nb::call_guard<nb::gil_scoped_release>())
      .def(
          "render",
          [](PyRenderer& r, int frames) {
            if (frames < 1) throw InputError("frames " + std::to_string(frames) + ": expected at least 1");
            std::optional<FrameReport> last;
            {
              nb::gil_scoped_release release;
              for (int f = 0; f < frames; ++f) {
                if (r.camera)
                  last.emplace(r.renderer.step(*r.camera));
                else
                  last.emplace(r.renderer.step());
              }
            }
            return reportDict(*last);
          },
          "frames"_a = 1, "Renders `frames` frames (the GIL released); returns the last one's report.")
      .def_prop_rw(
          "camera", [](const PyRenderer& r) { return r.camera; },
          [](PyRenderer& r, std::optional<Camera> c) { r.camera = c; },
          "The camera of the next frames; None: the scene's camera (path or orbit) of each frame.")
      .def(
          "scene_camera", [](PyRenderer& r, uint32_t f) { return r.renderer.session().cameraAt(f); }, "frame"_a)
      .def("restart_accumulation", [](PyRenderer& r) { r.renderer.restartAccumulation(); })
      .def_prop_ro("frames", [](const PyRenderer& r) { return r.renderer.frames(); })
      .def_prop_ro("accumulated_frames", [](PyRenderer& r) { return r.renderer.film().count(); })
      .def_prop_ro("width", [](PyRenderer& r) { return r.renderer.session().width(); })
      .def_prop_ro("height", [](PyRenderer& r) { return r.renderer.session().height(); })
      .def("image",
           [](PyRenderer& r) {
             auto& s = r.renderer.session();
             const auto& img = r.renderer.frameImage();
             if (img.empty()) return toNumpy(std::vector<Vec3>(size_t(s.width()) * s.height()), s.width(), s.height());
             return toNumpy(img, s.width(), s.height());
           })
      .def("accumulated",
           [](PyRenderer& r) {
             Image m = r.renderer.film().mean();
             return toNumpy(m.pixels, m.width, m.height);
           })
      .def(
          "display",
          [](PyRenderer& r, float exposure) {
            uint8_t* data = nullptr;
            {
              nb::gil_scoped_release release;
              data = toDisplay(r.renderer.film().mean(), exposure);
            }
            return owned(data, r.renderer.session().width(), r.renderer.session().height());
          },
          "exposure"_a = 0.0f, "The accumulated image as (height, width, 3) 8-bit sRGB, for display.")
      .def("json", [](const PyRenderer& r) { return r.renderer.json().dump(); })
      .def(
          "save",
          [](PyRenderer& r, const std::string& stem, float exposure, const std::string& extraJson) {
            nlohmann::json j = r.renderer.json();
            j["accumulated_frames"] = r.renderer.film().count();
            if (!extraJson.empty()) j["viewer"] = nlohmann::json::parse(extraJson);
            writeRun(stem, r.renderer.film().mean(), exposure, j);
          },
          "stem"_a, "exposure"_a = 0.0f, "extra_json"_a = "",
          "Writes STEM.exr, STEM.png and STEM.json of the accumulated image.");

  m.def(
      "reference",
      [](const std::shared_ptr<const LoadedScene>& scene, const std::vector<std::string>& sets,
         std::optional<Camera> camera, uint32_t frame, uint32_t spp, double relErr, int batch, uint64_t seed, int width,
         int height, double fps, const std::string& aov) {
        if (frame < 1) throw InputError("frame must be at least 1");
        if (spp < 1 || spp > (1u << 24)) throw InputError("spp " + std::to_string(spp) + ": expected 1 to 16777216");
        if (relErr < 0 || relErr >= 1) throw InputError("rel_err: expected 0 <= E < 1");
        if (batch < 1) throw InputError("batch must be at least 1");
        Image mean;
        double err = 0;
        uint64_t n = 0;
        {
          nb::gil_scoped_release release;
          Session session(common(scene, sets, width, height, seed, fps, aov), {"restirlab"}, scene);
          session.holdFrame(frame - 1);
          Film film(session.width(), session.height());
          err = renderReference(session, camera ? *camera : session.cameraAt(frame - 1),
                                ReferenceRequest{spp, relErr, batch}, film, [](uint64_t) { return true; });
          mean = film.mean();
          n = film.count();
        }
        return nb::make_tuple(toNumpy(mean.pixels, mean.width, mean.height), n, err);
      },
      "scene"_a, "sets"_a, "camera"_a, "frame"_a, "spp"_a, "rel_err"_a, "batch"_a, "seed"_a, "width"_a, "height"_a,
      "fps"_a, "aov"_a, "The MIS reference: (image, samples per pixel, relative standard error).");
}
