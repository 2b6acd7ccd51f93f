// Compressed glTF geometry (KHR_draco_mesh_compression with libdraco, EXT_meshopt_compression
// with libmeshoptimizer), decoded before tinygltf reads the file: tinygltf, as Debian builds it,
// reads neither.
#pragma once
#include <optional>
#include <string>
#include <vector>

namespace restir {

/// The names of the compression extensions decodeCompressedGltf implements.
inline bool isGltfCompressionExtension(const std::string& e) {
  return e == "KHR_draco_mesh_compression" || e == "EXT_meshopt_compression";
}

/// When the glTF file at `path` (text or GLB: `binary`) uses one of the compression extensions,
/// returns the same asset as a GLB in memory: every buffer in one binary chunk, each Draco
/// primitive's attributes and indices and each meshopt buffer view decoded into it (float
/// attributes, 32-bit indices), the extensions removed. Otherwise std::nullopt (the file is read
/// as it is). Throws InputError naming the file, the extension and the mesh or buffer view that
/// does not decode.
std::optional<std::vector<unsigned char>> decodeCompressedGltf(const std::string& path, bool binary);

}  // namespace restir
