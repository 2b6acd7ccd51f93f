#!/usr/bin/env python3
"""Writes the binary/encoded test inputs under tests/data (PNG textures, glTF buffers, GLB files).
Run from anywhere: python3 tests/data/make_test_data.py. Text inputs (.obj, .mtl, .json) are
checked in as they are."""
import base64, json, os, struct, zlib

HERE = os.path.dirname(os.path.abspath(__file__))


def png(w, h, rgb):  # rgb: list of rows of (r, g, b) bytes, row 0 = top
    raw = b"".join(b"\x00" + bytes(c for px in row for c in px) for row in rgb)
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xffffffff)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def write(rel, data):
    p = os.path.join(HERE, rel)
    os.makedirs(os.path.dirname(p), exist_ok=True)
    with open(p, "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())


def checker(a, b, n=2):
    return [[a if (x + y) % 2 == 0 else b for x in range(n)] for y in range(n)]


def glb(doc, binchunk):
    js = json.dumps(doc, separators=(",", ":")).encode()
    js += b" " * ((4 - len(js) % 4) % 4)
    binchunk += b"\x00" * ((4 - len(binchunk) % 4) % 4)
    total = 12 + 8 + len(js) + 8 + len(binchunk)
    return (struct.pack("<4sII", b"glTF", 2, total) + struct.pack("<I4s", len(js), b"JSON") + js
            + struct.pack("<I4s", len(binchunk), b"BIN\x00") + binchunk)


class Buf:
    def __init__(self):
        self.data = b""
        self.views = []
        self.accessors = []

    def add(self, fmt, values, comp, typ, count, target=None, minmax=None):
        while len(self.data) % 4:
            self.data += b"\x00"
        off = len(self.data)
        self.data += struct.pack("<" + fmt * len(values), *values)
        view = {"buffer": 0, "byteOffset": off, "byteLength": len(self.data) - off}
        if target:
            view["target"] = target
        self.views.append(view)
        acc = {"bufferView": len(self.views) - 1, "componentType": comp, "count": count, "type": typ}
        if minmax:
            acc["min"], acc["max"] = minmax
        self.accessors.append(acc)
        return len(self.accessors) - 1


def positions(buf, pts):
    flat = [c for p in pts for c in p]
    mn = [min(p[i] for p in pts) for i in range(3)]
    mx = [max(p[i] for p in pts) for i in range(3)]
    return buf.add("f", flat, 5126, "VEC3", len(pts), 34962, (mn, mx))


# ---- loaders/textured.png: 2x2 sRGB checker used by quad.mtl
write("loaders/checker.png", png(2, 2, checker((255, 0, 0), (0, 0, 255))))

# ---- loaders/tri.gltf (embedded base64 buffer and image) and loaders/tri.glb (same, binary)
buf = Buf()
quad = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
pos = positions(buf, quad)
uv = buf.add("f", [0, 1, 1, 1, 1, 0, 0, 0], 5126, "VEC2", 4, 34962)
idx = buf.add("H", [0, 1, 2, 0, 2, 3], 5123, "SCALAR", 6, 34963)
tri = positions(buf, [(0, 0, 0), (1, 0, 0), (0, 1, 0)])
tex_png = png(2, 2, checker((255, 255, 255), (128, 128, 128)))
doc = {
    "asset": {"version": "2.0", "generator": "restir make_test_data.py"},
    "extensionsUsed": ["KHR_materials_emissive_strength"],
    "scene": 0,
    "scenes": [{"nodes": [0, 2]}],
    "nodes": [
        {"name": "quad_node", "mesh": 0, "translation": [0, 0, -2],
         "rotation": [0, 0.7071067811865476, 0, 0.7071067811865476], "scale": [2, 2, 2], "children": [1]},
        {"name": "light_node", "mesh": 1, "translation": [0, 3, 0]},
        {"name": "camera_node", "camera": 0, "translation": [0, 1, 5]},
    ],
    "meshes": [
        {"name": "quad", "primitives": [{"attributes": {"POSITION": pos, "TEXCOORD_0": uv}, "indices": idx, "material": 0}]},
        {"name": "light", "primitives": [{"attributes": {"POSITION": tri}, "material": 1},
                                         {"attributes": {"POSITION": tri}, "mode": 1}]},
    ],
    "materials": [
        {"name": "textured", "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.25, 1.0, 1.0], "baseColorTexture": {"index": 0}}},
        {"name": "lamp", "emissiveFactor": [1.0, 0.5, 0.25], "doubleSided": True,
         "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4.0}}},
    ],
    "textures": [{"source": 0}],
    "images": [{"uri": "data:image/png;base64," + base64.b64encode(tex_png).decode()}],
    "cameras": [{"type": "perspective", "perspective": {"yfov": 0.7, "aspectRatio": 2.0, "znear": 0.1}}],
    "buffers": [{"byteLength": len(buf.data), "uri": "data:application/octet-stream;base64," + base64.b64encode(buf.data).decode()}],
    "bufferViews": buf.views,
    "accessors": buf.accessors,
}
write("loaders/tri.gltf", json.dumps(doc, indent=1))
# GLB: buffer and image in the BIN chunk.
bdoc = json.loads(json.dumps(doc))
bin_data = buf.data + b"\x00" * ((4 - len(buf.data) % 4) % 4)
img_off = len(bin_data)
bin_data += tex_png
bdoc["bufferViews"].append({"buffer": 0, "byteOffset": img_off, "byteLength": len(tex_png)})
bdoc["images"] = [{"bufferView": len(bdoc["bufferViews"]) - 1, "mimeType": "image/png"}]
bdoc["buffers"] = [{"byteLength": len(bin_data)}]
write("loaders/tri.glb", glb(bdoc, bin_data))

# ---- bad glTF/GLB inputs
bad = json.loads(json.dumps(doc))
bad["accessors"][idx]["count"] = 600  # indices accessor larger than its buffer view
write("bad/gltf_accessor_range.gltf", json.dumps(bad, indent=1))
bad = json.loads(json.dumps(doc))
b2 = Buf()
p2 = positions(b2, quad)
i2 = b2.add("H", [0, 1, 2, 0, 2, 7], 5123, "SCALAR", 6, 34963)  # index 7 of 4 vertices
bad = {"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
       "meshes": [{"name": "broken", "primitives": [{"attributes": {"POSITION": p2}, "indices": i2}]}],
       "buffers": [{"byteLength": len(b2.data), "uri": "data:application/octet-stream;base64," + base64.b64encode(b2.data).decode()}],
       "bufferViews": b2.views, "accessors": b2.accessors}
write("bad/gltf_index_range.gltf", json.dumps(bad, indent=1))
nan = json.loads(json.dumps(bad))
b3 = Buf()
p3 = positions(b3, [(0, 0, 0), (1, 0, 0), (0, float("nan"), 0)])
nan["meshes"] = [{"name": "nan_mesh", "primitives": [{"attributes": {"POSITION": p3}}]}]
del b3.accessors[p3]["min"], b3.accessors[p3]["max"]
nan["buffers"] = [{"byteLength": len(b3.data), "uri": "data:application/octet-stream;base64," + base64.b64encode(b3.data).decode()}]
nan["bufferViews"], nan["accessors"] = b3.views, b3.accessors
write("bad/gltf_nan.gltf", json.dumps(nan, indent=1))
neg = json.loads(json.dumps(doc))
neg["materials"][1]["emissiveFactor"] = [1.0, -0.5, 0.25]
write("bad/gltf_negative_emission.gltf", json.dumps(neg, indent=1))
miss = json.loads(json.dumps(doc))
miss["images"] = [{"uri": "no_such_texture.png"}]
write("bad/gltf_missing_texture.gltf", json.dumps(miss, indent=1))
text = json.dumps(doc, indent=1)
write("bad/gltf_truncated.gltf", text[: len(text) // 2])
write("bad/gltf_garbled.gltf", '{"asset": {"version": "2.0"}, "meshes": [{"primitives": [{"attributes": {"POSITION": "zero"}}]}]}\n')
g = glb(bdoc, bin_data)
write("bad/glb_truncated.glb", g[: len(g) // 2])
write("bad/glb_garbled.glb", g[:12] + bytes((b * 37 + 11) & 0xff for b in g[12:200]))

# ---- sponza_like: one mesh with three textured primitives under a root node scaled by 0.008
sb = Buf()
prims = []
shapes = {
    "floor": ([(-600, 0, -300), (600, 0, -300), (600, 0, 300), (-600, 0, 300)], [0, 2, 1, 0, 3, 2], "H"),
    "wall": ([(-600, 0, -300), (600, 0, -300), (600, 800, -300), (-600, 800, -300)], [0, 1, 2, 0, 2, 3], "B"),
    "curtain": ([(-200, 100, -100), (0, 100, -50), (200, 100, -100), (-200, 500, -100), (0, 500, -50), (200, 500, -100)],
                [0, 1, 4, 0, 4, 3, 1, 2, 5, 1, 5, 4], "I"),
}
comp = {"B": 5121, "H": 5123, "I": 5125}
for mi, (name, (pts, ind, f)) in enumerate(shapes.items()):
    p = positions(sb, pts)
    t = sb.add("f", [c for q in pts for c in (q[0] / 400.0, q[1] / 400.0 + q[2] / 400.0)], 5126, "VEC2", len(pts), 34962)
    n = sb.add("f", [0.0, 0.0, 1.0] * len(pts), 5126, "VEC3", len(pts), 34962)
    i = sb.add(f, ind, comp[f], "SCALAR", len(ind), 34963)
    prims.append({"attributes": {"NORMAL": n, "POSITION": p, "TEXCOORD_0": t}, "indices": i, "material": mi, "mode": 4})
colours = [((200, 180, 150), (150, 130, 100)), ((180, 90, 60), (120, 60, 40)), ((160, 20, 30), (100, 10, 20))]
for k, name in enumerate(shapes):
    write(f"sponza_like/{name}.png", png(4, 4, checker(*colours[k], n=4)))
sdoc = {
    "asset": {"version": "2.0", "generator": "restir make_test_data.py (Sponza-like layout)"},
    "scene": 0,
    "scenes": [{"name": "Scene", "nodes": [0]}],
    "nodes": [{"name": "root", "scale": [0.008, 0.008, 0.008], "children": [1]},
              {"name": "sponza_like", "mesh": 0}],
    "meshes": [{"name": "sponza_like_mesh", "primitives": prims}],
    "materials": [{"name": n, "pbrMetallicRoughness": {"baseColorTexture": {"index": k}, "metallicFactor": 0.0},
                   "alphaMode": "OPAQUE"} for k, n in enumerate(shapes)],
    "textures": [{"sampler": 0, "source": k} for k in range(3)],
    "samplers": [{"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}],
    "images": [{"uri": f"{n}.png", "mimeType": "image/png"} for n in shapes],
    "buffers": [{"byteLength": len(sb.data), "uri": "sponza_like.bin"}],
    "bufferViews": sb.views,
    "accessors": sb.accessors,
}
write("sponza_like/sponza_like.bin", sb.data)
write("sponza_like/sponza_like.gltf", json.dumps(sdoc, indent=1))

# ---- loaders/animated.gltf: a static floor and a lamp that moves (translation LINEAR over
# 0..1 s, rotation LINEAR about y over 0..2 s); the lamp's mesh is on a child of the animated
# node, offset by (0, 0.5, 0). Expected poses: tests/test_animation.cpp.
ab = Buf()
floor = positions(ab, [(-2, 0, -2), (2, 0, -2), (2, 0, 2), (-2, 0, 2)])
floor_idx = ab.add("H", [0, 2, 1, 0, 3, 2], 5123, "SCALAR", 6, 34963)
lamp = positions(ab, [(0, 0, 0), (0.5, 0, 0), (0, 0, 0.5)])
t_in = ab.add("f", [0.0, 1.0], 5126, "SCALAR", 2, None, ([0.0], [1.0]))
t_out = ab.add("f", [0, 1, 0, 1, 1, 0], 5126, "VEC3", 2)
r_in = ab.add("f", [0.0, 2.0], 5126, "SCALAR", 2, None, ([0.0], [2.0]))
r_out = ab.add("f", [0, 0, 0, 1, 0, 0.7071067811865476, 0, 0.7071067811865476], 5126, "VEC4", 2)
adoc = {
    "asset": {"version": "2.0", "generator": "restir make_test_data.py"},
    "scene": 0,
    "scenes": [{"nodes": [0, 1]}],
    "nodes": [
        {"name": "floor", "mesh": 0},
        {"name": "mover", "translation": [0, 1, 0], "children": [2]},
        {"name": "lamp", "mesh": 1, "translation": [0, 0.5, 0]},
    ],
    "meshes": [
        {"name": "floor", "primitives": [{"attributes": {"POSITION": floor}, "indices": floor_idx, "material": 0}]},
        {"name": "lamp", "primitives": [{"attributes": {"POSITION": lamp}, "material": 1}]},
    ],
    "materials": [{"name": "grey"}, {"name": "lamp", "emissiveFactor": [1.0, 1.0, 1.0], "doubleSided": True}],
    "animations": [{"name": "move", "channels": [{"sampler": 0, "target": {"node": 1, "path": "translation"}},
                                                 {"sampler": 1, "target": {"node": 1, "path": "rotation"}}],
                    "samplers": [{"input": t_in, "output": t_out, "interpolation": "LINEAR"},
                                 {"input": r_in, "output": r_out, "interpolation": "LINEAR"}]}],
    "buffers": [{"byteLength": len(ab.data), "uri": "data:application/octet-stream;base64," + base64.b64encode(ab.data).decode()}],
    "bufferViews": ab.views,
    "accessors": ab.accessors,
}
write("loaders/animated.gltf", json.dumps(adoc, indent=1))
cubic = json.loads(json.dumps(adoc))
cubic["animations"][0]["samplers"][0]["interpolation"] = "CUBICSPLINE"
write("bad/gltf_anim_cubic.gltf", json.dumps(cubic, indent=1))
nested = json.loads(json.dumps(adoc))
nested["animations"][0]["channels"][1]["target"]["node"] = 2  # the lamp under the moving node
write("bad/gltf_anim_nested.gltf", json.dumps(nested, indent=1))

# ---- glTF extensions, quantization, sparse accessors, texture transforms (tests/test_loaders.cpp)
opt = json.loads(json.dumps(doc))
opt["extensionsUsed"] = ["KHR_materials_emissive_strength", "EXT_made_up_optional"]
write("loaders/ext_optional.gltf", json.dumps(opt, indent=1))
req = json.loads(json.dumps(doc))
req["extensionsUsed"] = ["KHR_materials_emissive_strength", "EXT_made_up_required"]
req["extensionsRequired"] = ["EXT_made_up_required"]
write("bad/gltf_ext_required.gltf", json.dumps(req, indent=1))


def gltf_doc(b, nodes, meshes, materials, extra=None):
    d = {"asset": {"version": "2.0", "generator": "restir make_test_data.py"}, "scene": 0,
         "scenes": [{"nodes": list(range(len(nodes)))}], "nodes": nodes, "meshes": meshes, "materials": materials,
         "buffers": [{"byteLength": len(b.data),
                      "uri": "data:application/octet-stream;base64," + base64.b64encode(b.data).decode()}],
         "bufferViews": b.views, "accessors": b.accessors}
    d.update(extra or {})
    return d


# Quantized: POSITION as normalized SHORT (32767 = 1), under a node scale of 2; TEXCOORD_0 as
# normalized UNSIGNED_BYTE (255 = 1).
qb = Buf()
# Vertex attributes padded to 4-byte strides, as glTF requires (a short VEC3 takes 8 bytes).
qpos = qb.add("h", [0, 0, 0, 0, 32767, 0, 0, 0, 32767, 32767, 0, 0, 0, 32767, 0, 0], 5122, "VEC3", 4, 34962,
              ([0, 0, 0], [32767, 32767, 0]))
qb.accessors[qpos]["normalized"] = True
qb.views[qb.accessors[qpos]["bufferView"]]["byteStride"] = 8
quv = qb.add("B", [0, 255, 0, 0, 255, 255, 0, 0, 255, 0, 0, 0, 0, 0, 0, 0], 5121, "VEC2", 4, 34962)
qb.accessors[quv]["normalized"] = True
qb.views[qb.accessors[quv]["bufferView"]]["byteStride"] = 4
qidx = qb.add("H", [0, 1, 2, 0, 2, 3], 5123, "SCALAR", 6, 34963)
write("loaders/quantized.gltf", json.dumps(gltf_doc(
    qb, [{"name": "q", "mesh": 0, "scale": [2, 2, 2]}],
    [{"primitives": [{"attributes": {"POSITION": qpos, "TEXCOORD_0": quv}, "indices": qidx, "material": 0}]}],
    [{"name": "lamp", "emissiveFactor": [1, 1, 1]}],
    {"extensionsUsed": ["KHR_mesh_quantization"], "extensionsRequired": ["KHR_mesh_quantization"]}), indent=1))
unq = json.loads(open(os.path.join(HERE, "loaders/quantized.gltf")).read())
del unq["extensionsUsed"], unq["extensionsRequired"]
write("bad/gltf_quantized_undeclared.gltf", json.dumps(unq, indent=1))

# Sparse: a triangle whose vertex 1 is replaced by (3, 0, 0); a second one with no buffer view
# (zeros) and every vertex sparse.
sb2 = Buf()
spos = positions(sb2, [(0, 0, 0), (1, 0, 0), (0, 1, 0)])
sidx = sb2.add("B", [1], 5121, "SCALAR", 1)
sval = sb2.add("f", [3, 0, 0], 5126, "VEC3", 1)
zidx = sb2.add("H", [0, 1, 2], 5123, "SCALAR", 3)
zval = sb2.add("f", [0, 0, 5, 1, 0, 5, 0, 1, 5], 5126, "VEC3", 3)
sb2.accessors[spos]["sparse"] = {"count": 1, "indices": {"bufferView": sb2.accessors[sidx]["bufferView"], "componentType": 5121},
                                 "values": {"bufferView": sb2.accessors[sval]["bufferView"]}}
sb2.accessors.append({"componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 5], "max": [1, 1, 5],
                      "sparse": {"count": 3, "indices": {"bufferView": sb2.accessors[zidx]["bufferView"], "componentType": 5123},
                                 "values": {"bufferView": sb2.accessors[zval]["bufferView"]}}})
zpos = len(sb2.accessors) - 1
write("loaders/sparse.gltf", json.dumps(gltf_doc(
    sb2, [{"name": "s", "mesh": 0}],
    [{"primitives": [{"attributes": {"POSITION": spos}, "material": 0}, {"attributes": {"POSITION": zpos}, "material": 0}]}],
    [{"name": "lamp", "emissiveFactor": [1, 1, 1]}]), indent=1))

# Texture transform: TEXCOORD_1 holds the quad's coordinates (TEXCOORD_0 is a decoy), the base
# colour texture's KHR_texture_transform says offset, rotation, scale and texCoord 1; the
# normal texture's image is not an image (it must not be decoded: only base colour is used).
tb = Buf()
tpos = positions(tb, [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)])
tuv0 = tb.add("f", [0.5] * 8, 5126, "VEC2", 4, 34962)
tuv1 = tb.add("f", [0, 1, 1, 1, 1, 0, 0, 0], 5126, "VEC2", 4, 34962)
tidx = tb.add("H", [0, 1, 2, 0, 2, 3], 5123, "SCALAR", 6, 34963)
checker4 = png(4, 4, checker((255, 0, 0), (0, 0, 255), n=4))
tdoc = gltf_doc(
    tb, [{"name": "t", "mesh": 0}],
    [{"primitives": [{"attributes": {"POSITION": tpos, "TEXCOORD_0": tuv0, "TEXCOORD_1": tuv1}, "indices": tidx,
                      "material": 0}]}],
    [{"name": "tiled", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0, "extensions": {
        "KHR_texture_transform": {"offset": [0.25, 0.5], "rotation": 0.3, "scale": [4, 2], "texCoord": 1}}}},
      "normalTexture": {"index": 1}}],
    {"extensionsUsed": ["KHR_texture_transform"], "extensionsRequired": ["KHR_texture_transform"],
     "textures": [{"source": 0}, {"source": 1}],
     "images": [{"uri": "data:image/png;base64," + base64.b64encode(checker4).decode()},
                {"uri": "data:image/png;base64," + base64.b64encode(b"not an image at all").decode()}]})
write("loaders/texture_transform.gltf", json.dumps(tdoc, indent=1))
bad_base = json.loads(json.dumps(tdoc))
bad_base["textures"] = [{"source": 1}, {"source": 0}]
write("bad/gltf_bad_base_image.gltf", json.dumps(bad_base, indent=1))

# Compression (KHR_draco_mesh_compression, EXT_meshopt_compression): loaders/ico.glb, an
# icosphere (two subdivisions: 162 vertices, 320 triangles) with normals and coordinates over a
# floor, lit by an emissive triangle; tests/data/make_compressed.sh makes ico_draco.glb and
# ico_meshopt.glb from it with glTF-Transform.
def icosphere(levels):
    t = (1 + 5 ** 0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6),
         (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10),
         (8, 6, 7), (9, 8, 1)]
    v = [tuple(c / sum(x * x for x in p) ** 0.5 for c in p) for p in v]
    for _ in range(levels):
        mid, nf = {}, []
        def m(a, b):
            k = (min(a, b), max(a, b))
            if k not in mid:
                p = [(v[a][i] + v[b][i]) / 2 for i in range(3)]
                n = sum(x * x for x in p) ** 0.5
                v.append(tuple(c / n for c in p))
                mid[k] = len(v) - 1
            return mid[k]
        for a, b, c in f:
            ab, bc, ca = m(a, b), m(b, c), m(c, a)
            nf += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        f = nf
    return v, f


import math  # noqa: E402
iv, ifaces = icosphere(2)
ib = Buf()
ipos = positions(ib, [(x, y + 1.2, z) for x, y, z in iv])
inrm = ib.add("f", [c for p in iv for c in p], 5126, "VEC3", len(iv), 34962)
iuv = ib.add("f", [c for x, y, z in iv for c in (0.5 + math.atan2(z, x) / (2 * math.pi), 0.5 - math.asin(y) / math.pi)],
             5126, "VEC2", len(iv), 34962)
iidx = ib.add("H", [i for tri in ifaces for i in tri], 5123, "SCALAR", 3 * len(ifaces), 34963)
fpos = positions(ib, [(-3, 0, -3), (3, 0, -3), (3, 0, 3), (-3, 0, 3)])
fidx = ib.add("H", [0, 2, 1, 0, 3, 2], 5123, "SCALAR", 6, 34963)
lpos = positions(ib, [(-1, 3.5, -1), (1, 3.5, -1), (0, 3.5, 1)])
idoc = gltf_doc(
    ib, [{"name": "ball", "mesh": 0}, {"name": "floor", "mesh": 1}, {"name": "lamp", "mesh": 2}],
    [{"primitives": [{"attributes": {"POSITION": ipos, "NORMAL": inrm, "TEXCOORD_0": iuv}, "indices": iidx,
                      "material": 0}]},
     {"primitives": [{"attributes": {"POSITION": fpos}, "indices": fidx, "material": 0}]},
     {"primitives": [{"attributes": {"POSITION": lpos}, "material": 1}]}],
    [{"name": "grey", "pbrMetallicRoughness": {"baseColorFactor": [0.7, 0.7, 0.7, 1]}},
     {"name": "lamp", "emissiveFactor": [1, 1, 1], "extensions": {"KHR_materials_emissive_strength": {
         "emissiveStrength": 20}}}],
    {"extensionsUsed": ["KHR_materials_emissive_strength"]})
idoc["buffers"] = [{"byteLength": len(ib.data)}]
write("loaders/ico.glb", glb(idoc, ib.data))

# Emissive texture (tests/test_analytic.cpp, Analytic.*EmissiveTexture*): the analytic scene of
# test_analytic.cpp (a plane under a 1x1 emitter at z = 1 facing down) as glTF, the emitter's
# emission = factor (2, 1.5, 1) x a 2x2 texture: texel (0, 0) white, (1, 1) orange (255, 128, 0),
# the other two black. Texture coordinates (x + 0.5, y + 0.5): texel (i, j) is the quadrant
# x in [-0.5 + i/2, i/2], y in [-0.5 + j/2, j/2].
eb = Buf()
epos = positions(eb, [(-50, -50, 0), (50, -50, 0), (50, 50, 0), (-50, 50, 0)])
eidx = eb.add("H", [0, 1, 2, 0, 2, 3], 5123, "SCALAR", 6, 34963)
corners = [(-0.5, -0.5, 1), (-0.5, 0.5, 1), (0.5, 0.5, 1), (0.5, -0.5, 1)]
lpos2 = positions(eb, corners)
luv = eb.add("f", [c for x, y, z in corners for c in (x + 0.5, y + 0.5)], 5126, "VEC2", 4, 34962)
lidx = eb.add("H", [0, 1, 2, 0, 2, 3], 5123, "SCALAR", 6, 34963)
etex = png(2, 2, [[(255, 255, 255), (0, 0, 0)], [(0, 0, 0), (255, 128, 0)]])
write("loaders/emissive_texture.gltf", json.dumps(gltf_doc(
    eb, [{"name": "plane", "mesh": 0}, {"name": "light", "mesh": 1}],
    [{"primitives": [{"attributes": {"POSITION": epos}, "indices": eidx, "material": 0}]},
     {"primitives": [{"attributes": {"POSITION": lpos2, "TEXCOORD_0": luv}, "indices": lidx, "material": 1}]}],
    [{"name": "floor", "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.6, 0.7, 1]}},
     {"name": "checker_light", "pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1]},
      "emissiveFactor": [1, 0.75, 0.5], "emissiveTexture": {"index": 0},
      "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 2}}}],
    {"extensionsUsed": ["KHR_materials_emissive_strength"], "textures": [{"source": 0}],
     "images": [{"uri": "data:image/png;base64," + base64.b64encode(etex).decode()}]}), indent=1))
fine = json.loads(open(os.path.join(HERE, "loaders/emissive_texture.gltf")).read())
fine["materials"][1]["emissiveTexture"]["extensions"] = {"KHR_texture_transform": {"scale": [3000, 3000]}}
fine["extensionsUsed"].append("KHR_texture_transform")
write("bad/gltf_emissive_too_fine.gltf", json.dumps(fine, indent=1))
