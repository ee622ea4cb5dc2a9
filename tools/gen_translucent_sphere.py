#!/usr/bin/env python3
"""Writes fixtures/gltf/translucent_sphere.gltf: a UV sphere of radius 1 with
smooth (radial) normals and a subsurface material in its extras, the buffer
embedded as a base64 data URI so the fixture is one self-contained file.

Material: Jensen et al. 2001's Skimmilk with scale 10 (one scene unit = 10 mm,
so the sphere is 2 cm across), the schema README.md documents:
  "extras": {"murk": {"subsurface": {"preset": "Skimmilk", "scale": 10}}}

Usage: python3 tools/gen_translucent_sphere.py [OUT.gltf]   (standard library only)
"""

import base64
import json
import math
import os
import struct
import sys

RINGS = 24
SEGMENTS = 2 * RINGS
RADIUS = 1.0


def sphere():
    pos, nrm, idx = [], [], []
    for j in range(RINGS + 1):
        th = math.pi * j / RINGS
        for i in range(SEGMENTS + 1):
            ph = 2.0 * math.pi * i / SEGMENTS
            # y up, as glTF: poles on the y axis.
            d = (math.sin(th) * math.cos(ph), math.cos(th), -math.sin(th) * math.sin(ph))
            nrm.append(d)
            pos.append(tuple(RADIUS * c for c in d))
    for j in range(RINGS):
        for i in range(SEGMENTS):
            v = j * (SEGMENTS + 1) + i
            w = v + SEGMENTS + 1
            # Counter-clockwise seen from outside (glTF front faces).
            if j != 0:
                idx.append((v, w, v + 1))
            if j != RINGS - 1:
                idx.append((v + 1, w, w + 1))
    return pos, nrm, idx


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(root, "fixtures", "gltf", "translucent_sphere.gltf")
    pos, nrm, idx = sphere()
    pbytes = b"".join(struct.pack("<3f", *p) for p in pos)
    nbytes = b"".join(struct.pack("<3f", *n) for n in nrm)
    ibytes = b"".join(struct.pack("<3I", *t) for t in idx)
    blob = pbytes + nbytes + ibytes
    lo = [min(p[k] for p in pos) for k in range(3)]
    hi = [max(p[k] for p in pos) for k in range(3)]
    doc = {
        "asset": {"version": "2.0", "generator": "murk tools/gen_translucent_sphere.py"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "sphere"}],
        "meshes": [{
            "name": "sphere",
            "primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2, "material": 0}],
        }],
        "materials": [{
            "name": "Skimmilk",
            "pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.9, 0.9, 1.0]},
            "extras": {"murk": {"subsurface": {"preset": "Skimmilk", "scale": 10.0}}},
        }],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": len(pos), "type": "VEC3", "min": lo, "max": hi},
            {"bufferView": 1, "componentType": 5126, "count": len(nrm), "type": "VEC3"},
            {"bufferView": 2, "componentType": 5125, "count": 3 * len(idx), "type": "SCALAR"},
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": len(pbytes), "target": 34962},
            {"buffer": 0, "byteOffset": len(pbytes), "byteLength": len(nbytes), "target": 34962},
            {"buffer": 0, "byteOffset": len(pbytes) + len(nbytes), "byteLength": len(ibytes), "target": 34963},
        ],
        "buffers": [{
            "byteLength": len(blob),
            "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode("ascii"),
        }],
    }
    os.makedirs(os.path.dirname(out), exist_ok=True)
    tmp = out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    os.replace(tmp, out)
    print(f"wrote {out}: {len(pos)} vertices, {len(idx)} triangles")


if __name__ == "__main__":
    main()
