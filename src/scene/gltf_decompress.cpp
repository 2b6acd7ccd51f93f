#include "scene/gltf_decompress.h"

#include <draco/compression/decode.h>
#include <meshoptimizer.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <tiny_gltf.h>
#include <nlohmann/json.hpp>

#include "core/error.h"

namespace restir {

namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using Bytes = std::vector<unsigned char>;

/// The most decoded bytes one file may produce (a guard against a corrupt count).
constexpr size_t kMaxDecodedBytes = size_t(2) << 30;

class Decoder {
 public:
  Decoder(const std::string& path, bool binary) : path_(path), binary_(binary) {}

  std::optional<Bytes> run() {
    try {
      return decode();
    } catch (const json::exception& e) {  // a key of the wrong type
      fail(std::string("while decoding compressed geometry: ") + e.what());
    }
  }

 private:
  std::optional<Bytes> decode() {
    // Read: the JSON, and the GLB's binary chunk.
    if (!readFile()) return std::nullopt;
    auto has = [&](const char* list, const std::string& e) {
      if (!doc_.contains(list) || !doc_[list].is_array()) return false;
      for (const json& x : doc_[list])
        if (x.is_string() && x.get<std::string>() == e) return true;
      return false;
    };
    const bool draco =
        has("extensionsUsed", "KHR_draco_mesh_compression") || has("extensionsRequired", "KHR_draco_mesh_compression");
    const bool meshopt =
        has("extensionsUsed", "EXT_meshopt_compression") || has("extensionsRequired", "EXT_meshopt_compression");
    if (!draco && !meshopt) return std::nullopt;

    // Every buffer into one binary chunk; buffer views re-pointed at it.
    gatherBuffers();
    if (meshopt) decodeMeshopt();
    if (draco) decodeDraco();
    for (const char* list : {"extensionsUsed", "extensionsRequired"}) {
      if (!doc_.contains(list) || !doc_[list].is_array()) continue;
      json kept = json::array();
      for (const json& x : doc_[list])
        if (!(x.is_string() && isGltfCompressionExtension(x.get<std::string>()))) kept.push_back(x);
      doc_[list] = kept;
    }
    doc_["buffers"] = json::array({json{{"byteLength", bin_.size()}}});
    return glb();
  }

  [[noreturn]] void fail(const std::string& what) const { throw InputError(path_ + ": " + what); }

  bool readFile() {
    std::ifstream in(path_, std::ios::binary);
    if (!in) fail("cannot open file");
    std::stringstream ss;
    ss << in.rdbuf();
    const std::string file = ss.str();
    std::string text = file;
    if (binary_) {
      // GLB: a 12-byte header, then chunks of (length, type, data); the first is JSON.
      auto u32 = [&](size_t at) {
        uint32_t v = 0;
        std::memcpy(&v, file.data() + at, 4);
        return v;
      };
      if (file.size() < 20) return false;  // tinygltf reports the broken header
      const uint32_t jsonLength = u32(12);
      if (u32(16) != 0x4E4F534A || jsonLength > file.size() - 20) return false;
      text = file.substr(20, jsonLength);
      const size_t binAt = 20 + size_t(jsonLength);
      if (binAt + 8 <= file.size() && u32(binAt + 4) == 0x004E4942) {
        const uint32_t binLength = u32(binAt);
        if (binLength > file.size() - binAt - 8) fail("the GLB binary chunk runs past the end of the file");
        glbBin_.assign(file.begin() + long(binAt + 8), file.begin() + long(binAt + 8 + binLength));
      }
    }
    doc_ = json::parse(text, nullptr, false);
    return doc_.is_object();  // not JSON: tinygltf says where
  }

  static size_t number(const json& obj, const char* key, size_t def = 0) {
    if (!obj.contains(key)) return def;
    const json& v = obj[key];
    if (!v.is_number_unsigned()) return SIZE_MAX;  // flagged by the caller's range check
    return v.get<size_t>();
  }

  json& array(const char* key) {
    if (!doc_.contains(key)) doc_[key] = json::array();
    if (!doc_[key].is_array()) fail(std::string("'") + key + "' must be an array");
    return doc_[key];
  }

  /// Appends bytes to the combined binary chunk at a 16-byte boundary; returns their offset.
  size_t append(const unsigned char* data, size_t n) {
    while (bin_.size() % 16) bin_.push_back(0);
    const size_t at = bin_.size();
    if (at + n > kMaxDecodedBytes) fail("decoded geometry would exceed 2 GiB");
    bin_.insert(bin_.end(), data, data + n);
    return at;
  }

  /// Each buffer's bytes (the GLB chunk, a data URI or a file beside this one; a meshopt
  /// fallback buffer has none) appended to the combined chunk; views moved with them.
  void gatherBuffers() {
    json& buffers = array("buffers");
    base_.assign(buffers.size(), 0);
    sizes_.assign(buffers.size(), 0);
    for (size_t i = 0; i < buffers.size(); ++i) {
      const json& b = buffers[i];
      const std::string where = "buffers[" + std::to_string(i) + "]";
      if (!b.is_object()) fail(where + ": must be an object");
      Bytes data;
      if (b.contains("uri") && b["uri"].is_string()) {
        const std::string uri = b["uri"].get<std::string>();
        if (tinygltf::IsDataURI(uri)) {
          std::string mime;
          if (!tinygltf::DecodeDataURI(&data, mime, uri, 0, false)) fail(where + ": data URI does not decode");
        } else {
          const fs::path p = fs::path(path_).parent_path() / uri;
          std::ifstream in(p, std::ios::binary);
          if (!in) fail(where + ": cannot open " + p.string());
          data.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
        }
      } else if (i == 0 && binary_) {
        data = glbBin_;
      }  // else: a meshopt fallback buffer, whose views are all decoded below
      base_[i] = append(data.data(), data.size());
      sizes_[i] = data.size();
    }
    json& views = array("bufferViews");
    for (size_t v = 0; v < views.size(); ++v) {
      json& view = views[v];
      const size_t b = view.is_object() ? number(view, "buffer", SIZE_MAX) : SIZE_MAX;
      if (b >= base_.size()) fail("bufferViews[" + std::to_string(v) + "]: no such buffer");
      const size_t offset = number(view, "byteOffset");
      if (offset > sizes_[b] && !view.contains("extensions"))
        fail("bufferViews[" + std::to_string(v) + "]: byteOffset past the end of buffer " + std::to_string(b));
      view["buffer"] = 0;
      view["byteOffset"] = base_[b] + std::min(offset, sizes_[b]);
    }
  }

  /// EXT_meshopt_compression: each compressed view decoded (and unfiltered) into the chunk.
  void decodeMeshopt() {
    json& views = array("bufferViews");
    for (size_t v = 0; v < views.size(); ++v) {
      json& view = views[v];
      if (!view.contains("extensions") || !view["extensions"].contains("EXT_meshopt_compression")) continue;
      const std::string where = "bufferViews[" + std::to_string(v) + "] (EXT_meshopt_compression)";
      const json& e = view["extensions"]["EXT_meshopt_compression"];
      const size_t buffer = number(e, "buffer", SIZE_MAX), offset = number(e, "byteOffset"),
                   length = number(e, "byteLength", SIZE_MAX), stride = number(e, "byteStride", SIZE_MAX),
                   count = number(e, "count", SIZE_MAX);
      const std::string mode = e.value("mode", std::string()), filter = e.value("filter", std::string("NONE"));
      if (buffer >= sizes_.size()) fail(where + ": no such buffer");
      if (offset > sizes_[buffer] || length > sizes_[buffer] - offset)
        fail(where + ": bytes " + std::to_string(offset) + " + " + std::to_string(length) + " run past buffer " +
             std::to_string(buffer) + " of " + std::to_string(sizes_[buffer]) + " bytes");
      if (stride == 0 || stride > 256 || count > kMaxDecodedBytes / stride)
        fail(where + ": byteStride " + std::to_string(stride) + " or count out of range");
      const unsigned char* src = bin_.data() + base_[buffer] + offset;
      Bytes out(count * stride);
      int rc = 0;
      if (mode == "ATTRIBUTES") {
        if (stride % 4) fail(where + ": ATTRIBUTES byteStride must be a multiple of 4");
        rc = meshopt_decodeVertexBuffer(out.data(), count, stride, src, length);
      } else if (mode == "TRIANGLES" || mode == "INDICES") {
        if (stride != 2 && stride != 4) fail(where + ": " + mode + " byteStride must be 2 or 4");
        if (mode == "TRIANGLES" && count % 3) fail(where + ": TRIANGLES count must be a multiple of 3");
        rc = mode == "TRIANGLES" ? meshopt_decodeIndexBuffer(out.data(), count, stride, src, length)
                                 : meshopt_decodeIndexSequence(out.data(), count, stride, src, length);
      } else {
        fail(where + ": unknown mode '" + mode + "' (expected ATTRIBUTES, TRIANGLES or INDICES)");
      }
      if (rc != 0) fail(where + ": the data does not decode (meshoptimizer error " + std::to_string(rc) + ")");
      if (filter == "OCTAHEDRAL") {
        if (stride != 4 && stride != 8) fail(where + ": OCTAHEDRAL byteStride must be 4 or 8");
        meshopt_decodeFilterOct(out.data(), count, stride);
      } else if (filter == "QUATERNION") {
        if (stride != 8) fail(where + ": QUATERNION byteStride must be 8");
        meshopt_decodeFilterQuat(out.data(), count, stride);
      } else if (filter == "EXPONENTIAL") {
        meshopt_decodeFilterExp(out.data(), count, stride);
      } else if (filter != "NONE") {
        fail(where + ": unknown filter '" + filter + "'");
      }
      view["byteOffset"] = append(out.data(), out.size());
      view["byteLength"] = out.size();
      view["extensions"].erase("EXT_meshopt_compression");
      if (view["extensions"].empty()) view.erase("extensions");
    }
  }

  /// A new buffer view over `data` (in the chunk); returns its index.
  size_t addView(const Bytes& data) {
    json& views = array("bufferViews");
    views.push_back(json{{"buffer", 0}, {"byteOffset", append(data.data(), data.size())}, {"byteLength", data.size()}});
    return views.size() - 1;
  }

  /// KHR_draco_mesh_compression: each primitive's mesh decoded; its accessors re-pointed at
  /// float attributes and 32-bit indices in the chunk.
  void decodeDraco() {
    json& meshes = array("meshes");
    json& accessors = array("accessors");
    json& views = array("bufferViews");
    for (size_t m = 0; m < meshes.size(); ++m) {
      if (!meshes[m].is_object() || !meshes[m].contains("primitives") || !meshes[m]["primitives"].is_array()) continue;
      json& prims = meshes[m]["primitives"];
      for (size_t p = 0; p < prims.size(); ++p) {
        json& prim = prims[p];
        if (!prim.is_object() || !prim.contains("extensions") ||
            !prim["extensions"].contains("KHR_draco_mesh_compression"))
          continue;
        const std::string where =
            "meshes[" + std::to_string(m) + "].primitives[" + std::to_string(p) + "] (KHR_draco_mesh_compression)";
        const json& e = prim["extensions"]["KHR_draco_mesh_compression"];
        const size_t v = number(e, "bufferView", SIZE_MAX);
        if (v >= views.size()) fail(where + ": no such bufferView");
        const size_t at = number(views[v], "byteOffset"), length = number(views[v], "byteLength", SIZE_MAX);
        if (at > bin_.size() || length > bin_.size() - at) fail(where + ": its bufferView runs past its buffer");
        // Decode.
        draco::DecoderBuffer buffer;
        buffer.Init(reinterpret_cast<const char*>(bin_.data() + at), length);
        draco::Decoder decoder;
        auto decoded = decoder.DecodeMeshFromBuffer(&buffer);
        if (!decoded.ok()) fail(where + ": the data does not decode (" + decoded.status().error_msg_string() + ")");
        const std::unique_ptr<draco::Mesh> mesh = std::move(decoded).value();
        const size_t points = mesh->num_points();
        // The attributes, as floats.
        if (!e.contains("attributes") || !e["attributes"].is_object()) fail(where + ": no 'attributes'");
        if (!prim.contains("attributes") || !prim["attributes"].is_object()) fail(where + ": the primitive has none");
        std::vector<std::string> drop;
        for (const auto& [semantic, id] : e["attributes"].items()) {
          if (!id.is_number_unsigned()) fail(where + ": attributes." + semantic + " must be an id");
          if (!prim["attributes"].contains(semantic)) continue;  // compressed but not used
          if (semantic.rfind("JOINTS_", 0) == 0) {               // not read here; would need integers
            drop.push_back(semantic);
            continue;
          }
          const draco::PointAttribute* att = mesh->GetAttributeByUniqueId(id.get<uint32_t>());
          if (!att) fail(where + ": no Draco attribute with id " + std::to_string(id.get<uint32_t>()));
          const int n = att->num_components();
          if (n < 1 || n > 4) fail(where + ": attribute " + semantic + " has " + std::to_string(n) + " components");
          std::vector<float> values(points * size_t(n));
          for (size_t i = 0; i < points; ++i)
            if (!att->ConvertValue<float>(att->mapped_index(draco::PointIndex(uint32_t(i))), int8_t(n),
                                          values.data() + i * size_t(n)))
              fail(where + ": attribute " + semantic + " does not convert to float");
          const size_t acc = number(prim["attributes"], semantic.c_str(), SIZE_MAX);
          if (acc >= accessors.size()) fail(where + ": attributes." + semantic + ": no such accessor");
          Bytes bytes(values.size() * sizeof(float));
          std::memcpy(bytes.data(), values.data(), bytes.size());
          redirect(accessors[acc], addView(bytes), TINYGLTF_COMPONENT_TYPE_FLOAT, points);
        }
        for (const std::string& s : drop) prim["attributes"].erase(s);
        // The indices, 32-bit.
        std::vector<uint32_t> indices;
        indices.reserve(size_t(mesh->num_faces()) * 3);
        for (draco::FaceIndex f(0); f < mesh->num_faces(); ++f)
          for (int c = 0; c < 3; ++c) indices.push_back(mesh->face(f)[c].value());
        Bytes bytes(indices.size() * sizeof(uint32_t));
        std::memcpy(bytes.data(), indices.data(), bytes.size());
        const size_t view = addView(bytes);
        size_t acc = number(prim, "indices", SIZE_MAX);
        if (!prim.contains("indices")) {
          accessors.push_back(json{{"type", "SCALAR"}});
          acc = accessors.size() - 1;
          prim["indices"] = acc;
        }
        if (acc >= accessors.size()) fail(where + ": indices: no such accessor");
        redirect(accessors[acc], view, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, indices.size());
        prim["extensions"].erase("KHR_draco_mesh_compression");
        if (prim["extensions"].empty()) prim.erase("extensions");
      }
    }
  }

  static void redirect(json& accessor, size_t view, int componentType, size_t count) {
    accessor["bufferView"] = view;
    accessor["byteOffset"] = 0;
    accessor["componentType"] = componentType;
    accessor["count"] = count;
    accessor["normalized"] = false;
    accessor.erase("sparse");
  }

  Bytes glb() const {
    std::string text = doc_.dump();
    while (text.size() % 4) text.push_back(' ');
    Bytes bin = bin_;
    while (bin.size() % 4) bin.push_back(0);
    Bytes out;
    auto u32 = [&](uint32_t v) {
      const auto* b = reinterpret_cast<const unsigned char*>(&v);
      out.insert(out.end(), b, b + 4);
    };
    const size_t total = 12 + 8 + text.size() + 8 + bin.size();
    if (total > UINT32_MAX) fail("decoded file would exceed 4 GiB");
    u32(0x46546C67);  // "glTF"
    u32(2);
    u32(uint32_t(total));
    u32(uint32_t(text.size()));
    u32(0x4E4F534A);  // "JSON"
    out.insert(out.end(), text.begin(), text.end());
    u32(uint32_t(bin.size()));
    u32(0x004E4942);  // "BIN\0"
    out.insert(out.end(), bin.begin(), bin.end());
    return out;
  }

  std::string path_;
  bool binary_;
  json doc_;
  Bytes glbBin_, bin_;
  std::vector<size_t> base_, sizes_;  // each buffer's offset in bin_ and its size
};

}  // namespace

std::optional<std::vector<unsigned char>> decodeCompressedGltf(const std::string& path, bool binary) {
  return Decoder(path, binary).run();
}

}  // namespace restir
