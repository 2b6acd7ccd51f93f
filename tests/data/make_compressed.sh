#!/usr/bin/env bash
# Makes the compressed glTF test files from loaders/ico.glb (tests/data/make_test_data.py) with
# glTF-Transform 4.5.1 from npm (needs node and npm; CI does not: the outputs are committed):
#   loaders/ico_draco.glb    KHR_draco_mesh_compression (Draco's default quantization)
#   loaders/ico_meshopt.glb  EXT_meshopt_compression with KHR_mesh_quantization and its filters
#   loaders/pmndrs_suzi.glb, loaders/pmndrs_suzi_meshopt.glb  a registry package's Draco model and
#                            its meshopt re-encoding
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
TOOLS="${GLTF_TRANSFORM_DIR:-/tmp/restir-gltf-transform}"
if [ ! -x "$TOOLS/node_modules/.bin/gltf-transform" ]; then
  mkdir -p "$TOOLS"
  (cd "$TOOLS" && npm install --silent @gltf-transform/cli@4.5.1)
fi
GT="$TOOLS/node_modules/.bin/gltf-transform"
"$GT" draco "$HERE/loaders/ico.glb" "$HERE/loaders/ico_draco.glb"
# A Draco model from a registry package (CC0-1.0): @pmndrs/assets 1.7.0 models/suzi.glb (a
# base64 data URI in a JS module), and its meshopt re-encoding.
if [ ! -f "$TOOLS/package/models/suzi.glb.js" ]; then
  (cd "$TOOLS" && npm pack --silent @pmndrs/assets@1.7.0 >/dev/null && tar xzf pmndrs-assets-1.7.0.tgz package/models)
fi
python3 -c "import base64, re, sys; s = open(sys.argv[1]).read(); open(sys.argv[2], 'wb').write(base64.b64decode(re.search(r'base64,([A-Za-z0-9+/=]+)', s).group(1)))" \
  "$TOOLS/package/models/suzi.glb.js" "$HERE/loaders/pmndrs_suzi.glb"
"$GT" meshopt "$HERE/loaders/pmndrs_suzi.glb" "$HERE/loaders/pmndrs_suzi_meshopt.glb" --level high
"$GT" meshopt "$HERE/loaders/ico.glb" "$HERE/loaders/ico_meshopt.glb" --level high

# Broken copies for the bad-input corpus (tests/test_loaders.cpp).
python3 - "$HERE" <<'PY'
import json, struct, sys
here = sys.argv[1]

def read(p):
    d = open(p, "rb").read()
    n = struct.unpack("<I", d[12:16])[0]
    doc = json.loads(d[20:20 + n])
    m = struct.unpack("<I", d[20 + n:24 + n])[0]
    return doc, bytearray(d[28 + n:28 + n + m])

def write(p, doc, bin_):
    js = json.dumps(doc, separators=(",", ":")).encode()
    js += b" " * ((4 - len(js) % 4) % 4)
    bin_ = bytes(bin_) + b"\0" * ((4 - len(bin_) % 4) % 4)
    total = 12 + 8 + len(js) + 8 + len(bin_)
    open(p, "wb").write(struct.pack("<4sII", b"glTF", 2, total) + struct.pack("<I4s", len(js), b"JSON") + js
                        + struct.pack("<I4s", len(bin_), b"BIN\0") + bin_)

doc, bin_ = read(f"{here}/loaders/ico_draco.glb")
view = doc["bufferViews"][doc["meshes"][0]["primitives"][0]["extensions"]["KHR_draco_mesh_compression"]["bufferView"]]
start = view.get("byteOffset", 0)
for i in range(start + 8, start + view["byteLength"]):
    bin_[i] = (i * 37) & 255  # the header kept, the rest garbage
write(f"{here}/bad/glb_draco_corrupt.glb", doc, bin_)

doc, bin_ = read(f"{here}/loaders/ico_meshopt.glb")
doc["bufferViews"][1]["extensions"]["EXT_meshopt_compression"]["byteLength"] = 12
write(f"{here}/bad/glb_meshopt_corrupt.glb", doc, bin_)
doc, bin_ = read(f"{here}/loaders/ico_meshopt.glb")
doc["bufferViews"][2]["extensions"]["EXT_meshopt_compression"]["byteOffset"] = 1 << 20
write(f"{here}/bad/glb_meshopt_range.glb", doc, bin_)
PY
