#!/usr/bin/env python3
"""Generate murk's own small grid fixtures (nothing here came from outside).

  make_fixtures.py [--murk PATH] [--out DIR]

writes DIR/grids/smoke_blob.raw + .raw.json (a procedural cloud, 48^3 f32,
deterministic) and converts it with `murk convert` to DIR/vdb/smoke_blob.vdb.
DIR defaults to the repo's fixtures/, PATH to target/release/murk.

Only +, -, *, / and integer hashing are used (no libm), so every platform
writes the same bytes; tests/cli_convert.rs regenerates and compares."""
import argparse
import json
import os
import struct
import subprocess
import sys

N = 48
# World extent: off-origin and taller than wide, like a smoke column.
MIN = [-1.0, 0.0, -1.0]
MAX = [1.0, 2.0, 1.0]


def hash01(i, j, k, octave):
    # Integer lattice hash (Teschner et al. 2003 primes, then a murmur mix).
    h = (i * 73856093 ^ j * 19349663 ^ k * 83492791 ^ octave * 2654435761) & 0xFFFFFFFF
    h = ((h ^ (h >> 15)) * 0x2C1B3C6D) & 0xFFFFFFFF
    h = ((h ^ (h >> 12)) * 0x297A2D39) & 0xFFFFFFFF
    h ^= h >> 15
    return h / 4294967295.0


def smooth(t):
    return t * t * (3.0 - 2.0 * t)


def value_noise(x, y, z, octave):
    # Trilinear interpolation of lattice values with smoothstep weights; x, y, z >= 0.
    i, j, k = int(x), int(y), int(z)
    tx, ty, tz = smooth(x - i), smooth(y - j), smooth(z - k)

    def lerp(a, b, t):
        return a + (b - a) * t

    c = [[[hash01(i + a, j + b, k + d, octave) for d in (0, 1)] for b in (0, 1)] for a in (0, 1)]
    x00 = lerp(c[0][0][0], c[1][0][0], tx)
    x10 = lerp(c[0][1][0], c[1][1][0], tx)
    x01 = lerp(c[0][0][1], c[1][0][1], tx)
    x11 = lerp(c[0][1][1], c[1][1][1], tx)
    return lerp(lerp(x00, x10, ty), lerp(x01, x11, ty), tz)


def density(i, j, k):
    # Unit coordinates of the voxel centre, (i + 0.5)/N, as murk's dense grid.
    u = [(c + 0.5) / N for c in (i, j, k)]
    # Ellipsoidal falloff around the centre, slightly squashed at the bottom.
    p = [2.0 * u[0] - 1.0, 2.0 * u[1] - 1.0, 2.0 * u[2] - 1.0]
    r2 = p[0] * p[0] + 1.4 * p[1] * p[1] + p[2] * p[2]
    base = 1.0 - r2 / 0.75
    # Three octaves of value noise (fBm).
    n, amp, freq, norm = 0.0, 1.0, 4.0, 0.0
    for o in range(3):
        n += amp * value_noise(u[0] * freq + 1.0, u[1] * freq + 1.0, u[2] * freq + 1.0, o)
        norm += amp
        amp *= 0.5
        freq *= 2.0
    d = base + 0.9 * (n / norm - 0.5)
    return 0.0 if d <= 0.0 else min(1.5 * d, 1.0)


def main():
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    ap = argparse.ArgumentParser()
    ap.add_argument("--murk", default=os.path.join(repo, "target", "release", "murk"))
    ap.add_argument("--out", default=os.path.join(repo, "fixtures"))
    a = ap.parse_args()
    grids = os.path.join(a.out, "grids")
    vdbs = os.path.join(a.out, "vdb")
    os.makedirs(grids, exist_ok=True)
    os.makedirs(vdbs, exist_ok=True)
    raw = os.path.join(grids, "smoke_blob.raw")
    # x fastest: index = z*N*N + y*N + x.
    values = [density(x, y, z) for z in range(N) for y in range(N) for x in range(N)]
    with open(raw + ".tmp", "wb") as f:
        f.write(struct.pack("<%df" % len(values), *values))
    os.replace(raw + ".tmp", raw)
    side = {"dims": [N, N, N], "dtype": "f32", "byte_order": "little",
            "axis_order": "xyz", "min": MIN, "max": MAX}
    with open(raw + ".json.tmp", "w") as f:
        json.dump(side, f, indent=2)
        f.write("\n")
    os.replace(raw + ".json.tmp", raw + ".json")
    vdb = os.path.join(vdbs, "smoke_blob.vdb")
    r = subprocess.run([a.murk, "convert", raw, vdb, "--compression", "zip"])
    if r.returncode != 0:
        sys.exit("murk convert failed")


if __name__ == "__main__":
    main()
