#!/usr/bin/python3
"""A production-like smoke VDB and its scenes for benches/README.md
("Production asset: scale-aware defaults").

  /usr/bin/python3 tools/bench/make_production_vdb.py OUT_DIR [--scale S]

Writes OUT_DIR/prod_smoke.vdb: a billowing cloud of about 1.2 M active
voxels (a displaced sphere with three octaves of value noise, density
0..1, voxel size 0.476 world units as the asset in the issue), and
OUT_DIR/prod_smoke.toml: it under a distant and a point light, single
scattering, 160x160 at 4 spp, no step given (murk's defaults).
`--scale S` writes prod_smoke_S.toml: the same scene with geometry x S and
sigma / S (the point light's intensity x S^2), for the scale table.
Needs pyopenvdb and numpy (Debian's python3-openvdb); run with /usr/bin/python3.
"""
import argparse
import os

import numpy as np
import pyopenvdb as vdb

N = 160  # index box edge
VOXEL = 0.476


def value_noise(shape, cells, rng):
    """Smooth noise: a coarse random lattice, trilinearly upsampled."""
    c = rng.random((cells + 1,) * 3).astype(np.float32)
    axes = [np.linspace(0, cells, s, endpoint=False, dtype=np.float32) for s in shape]
    i = [np.floor(a).astype(int) for a in axes]
    f = [a - np.floor(a) for a in axes]
    f = [x * x * (3 - 2 * x) for x in f]
    out = np.zeros(shape, np.float32)
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                w = (
                    (f[0] if dx else 1 - f[0])[:, None, None]
                    * (f[1] if dy else 1 - f[1])[None, :, None]
                    * (f[2] if dz else 1 - f[2])[None, None, :]
                )
                out += w * c[np.ix_(i[0] + dx, i[1] + dy, i[2] + dz)]
    return out


def cloud():
    rng = np.random.default_rng(29)
    g = (np.arange(N, dtype=np.float32) + 0.5) / N * 2 - 1
    x, y, z = np.meshgrid(g, g, g, indexing="ij")
    r = np.sqrt(x * x + 1.3 * y * y + z * z)
    n = sum(value_noise((N, N, N), c, rng) * a for c, a in ((4, 0.5), (9, 0.3), (20, 0.2)))
    d = np.clip((0.86 + 0.45 * (n - 0.5) - r) * 6.0, 0.0, 1.0)
    return d


def scene_text(vdb_name, s):
    v = lambda a: a * s
    sig = lambda a: a / s
    return f"""# Production-like asset (tools/bench/make_production_vdb.py), scale {s}.
[camera]
from = [0, {v(10.0)}, {v(-110.0)}]
to = [0, 0, 0]
fov = 40

[film]
width = 160
height = 160
spp = 4

[integrator]
kind = "single"

[background]
radiance = [0.02, 0.025, 0.04]

[[volume]]
kind = "grid"
density = {{ vdb = "{vdb_name}" }}
transform = {{ scale = [{s}, {s}, {s}] }}
sigma_a = [{sig(0.02)}, {sig(0.02)}, {sig(0.02)}]
sigma_s = [{sig(0.4)}, {sig(0.4)}, {sig(0.4)}]
phase = {{ kind = "hg", g = 0.4 }}

[[light]]
kind = "distant"
direction = [-0.4, -1.0, 0.5]
L = [2.0, 1.9, 1.7]

[[light]]
kind = "point"
position = [{v(60.0)}, {v(20.0)}, {v(-50.0)}]
intensity = [{4000.0 * s * s}, {3600.0 * s * s}, {3000.0 * s * s}]
"""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--scale", type=float)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    path = os.path.join(a.out, "prod_smoke.vdb")
    if a.scale is not None:
        with open(os.path.join(a.out, f"prod_smoke_{a.scale:g}.toml"), "w") as f:
            f.write(scene_text("prod_smoke.vdb", a.scale))
        return
    d = cloud()
    grid = vdb.FloatGrid()
    grid.copyFromArray(d, ijk=(-N // 2, -N // 2, -N // 2), tolerance=1e-4)
    grid.name = "density"
    grid.gridClass = vdb.GridClass.FOG_VOLUME
    grid.transform = vdb.createLinearTransform(voxelSize=VOXEL)
    vdb.write(path, grids=[grid])
    print(f"{path}: {grid.activeVoxelCount()} active voxels, voxel {VOXEL}")
    with open(os.path.join(a.out, "prod_smoke.toml"), "w") as f:
        f.write(scene_text("prod_smoke.vdb", 1.0))


if __name__ == "__main__":
    main()
