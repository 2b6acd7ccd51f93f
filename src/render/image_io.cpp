#include "render/image_io.h"

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <stb_image_write.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "core/error.h"

namespace restir {

namespace {
std::string tempName(const std::string& path) {
  namespace fs = std::filesystem;
  fs::path p(path);
  std::string name = ".";  // appended, not "." + ...: GCC 12 warns wrongly (-Wrestrict) on that form
  name += p.filename().string();
  name += ".partial";
  return (p.parent_path() / name).string();
}
void commit(const std::string& tmp, const std::string& path) {
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw std::runtime_error("cannot write " + path);
  }
}
}  // namespace

void writeExr(const std::string& path, const Image& img) {
  std::string tmp = tempName(path);
  std::vector<float> r(img.pixels.size()), g(r.size()), b(r.size());
  for (size_t i = 0; i < r.size(); ++i) {
    r[i] = img.pixels[i].x;
    g[i] = img.pixels[i].y;
    b[i] = img.pixels[i].z;
  }
  try {
    Imf::Header header(img.width, img.height);
    header.compression() = Imf::ZIP_COMPRESSION;
    for (const char* c : {"R", "G", "B"}) header.channels().insert(c, Imf::Channel(Imf::FLOAT));
    Imf::OutputFile file(tmp.c_str(), header);
    Imf::FrameBuffer fb;
    size_t xs = sizeof(float), ys = sizeof(float) * size_t(img.width);
    fb.insert("R", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(r.data()), xs, ys));
    fb.insert("G", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(g.data()), xs, ys));
    fb.insert("B", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(b.data()), xs, ys));
    file.setFrameBuffer(fb);
    file.writePixels(img.height);
  } catch (const std::exception& e) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw std::runtime_error("cannot write " + path + ": " + e.what());
  }
  commit(tmp, path);
}

Image readExr(const std::string& path) {
  if (!std::filesystem::exists(path)) throw InputError(path + ": no such file");
  try {
    Imf::InputFile file(path.c_str());
    auto dw = file.header().dataWindow();
    Image img;
    img.width = dw.max.x - dw.min.x + 1;
    img.height = dw.max.y - dw.min.y + 1;
    size_t n = size_t(img.width) * size_t(img.height);
    for (const char* c : {"R", "G", "B"})
      if (!file.header().channels().findChannel(c)) throw InputError(path + ": no channel " + c);
    std::vector<float> r(n), g(n), b(n);
    Imf::FrameBuffer fb;
    size_t xs = sizeof(float), ys = sizeof(float) * size_t(img.width);
    long off = -(long(dw.min.x) + long(dw.min.y) * long(img.width));
    fb.insert("R", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(r.data() + off), xs, ys));
    fb.insert("G", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(g.data() + off), xs, ys));
    fb.insert("B", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(b.data() + off), xs, ys));
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
    img.pixels.resize(n);
    for (size_t i = 0; i < n; ++i) img.pixels[i] = {r[i], g[i], b[i]};
    return img;
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(path + ": cannot read EXR: " + e.what());
  }
}

unsigned char srgb8(float v) {
  v = std::isfinite(v) ? std::clamp(v, 0.0f, 1.0f) : 0.0f;
  float s = v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
  return (unsigned char)std::lround(s * 255.0f);
}

void writePng(const std::string& path, const Image& img, float exposure) {
  std::vector<unsigned char> px(img.pixels.size() * 3);
  float scale = std::exp2(exposure);
  for (size_t i = 0; i < img.pixels.size(); ++i) {
    px[3 * i] = srgb8(img.pixels[i].x * scale);
    px[3 * i + 1] = srgb8(img.pixels[i].y * scale);
    px[3 * i + 2] = srgb8(img.pixels[i].z * scale);
  }
  std::string tmp = tempName(path);
  if (!stbi_write_png(tmp.c_str(), img.width, img.height, 3, px.data(), img.width * 3))
    throw std::runtime_error("cannot write " + path);
  commit(tmp, path);
}

void writeTextAtomic(const std::string& path, const std::string& text) {
  std::string tmp = tempName(path);
  {
    std::ofstream f(tmp, std::ios::binary);
    f << text;
    if (!f) throw std::runtime_error("cannot write " + path);
  }
  commit(tmp, path);
}

namespace {
void checkSameSize(const Image& a, const Image& b, const char* what) {
  if (a.width != b.width || a.height != b.height)
    throw InputError(std::string(what) + ": image sizes differ (" + std::to_string(a.width) + "x" +
                     std::to_string(a.height) + " against " + std::to_string(b.width) + "x" + std::to_string(b.height) +
                     ")");
}
}  // namespace

double relMse(const Image& a, const Image& ref) {
  checkSameSize(a, ref, "relMSE");
  double s = 0;
  for (size_t i = 0; i < a.pixels.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      const double d = double(a.pixels[i][c]) - double(ref.pixels[i][c]), r = double(ref.pixels[i][c]);
      s += d * d / (r * r + 0.01);
    }
  return a.pixels.empty() ? 0.0 : s / (3.0 * double(a.pixels.size()));
}

double rmse(const Image& a, const Image& b) {
  checkSameSize(a, b, "RMSE");
  double s = 0;
  for (size_t i = 0; i < a.pixels.size(); ++i) {
    Vec3 d = a.pixels[i] - b.pixels[i];
    s += double(d.x) * d.x + double(d.y) * d.y + double(d.z) * d.z;
  }
  return std::sqrt(s / (3.0 * double(a.pixels.size())));
}

}  // namespace restir
