#!/usr/bin/python3
"""A large VDB for load-time measurements (benches/README.md, "Load time").

  /usr/bin/python3 tools/bench/make_load_vdb.py OUT_DIR

Writes OUT_DIR/big.vdb: a 256^3 fog sphere, density clip(1.2 - r, 0, 1)
times uniform noise in [0.5, 1) (seed 1), voxel 0.01 (13 299 632 active
voxels, 48.6 MB), and OUT_DIR/big.toml: an emission render of it.
Needs pyopenvdb and numpy (Debian's python3-openvdb); run with /usr/bin/python3.
"""
import os
import sys

import numpy as np
import pyopenvdb as vdb

SCENE = """[camera]
from = [0, 0, -5]
to = [0, 0, 0]
fov = 40
[film]
width = 64
height = 64
spp = 1
[integrator]
kind = "emission"
[[volume]]
kind = "grid"
density = { vdb = "big.vdb" }
sigma_a = [1, 1, 1]
"""


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    n = 256
    rng = np.random.default_rng(1)
    x = np.linspace(-1, 1, n, dtype=np.float32)
    r = np.sqrt(x[:, None, None] ** 2 + x[None, :, None] ** 2 + x[None, None, :] ** 2)
    noise = 0.5 + 0.5 * rng.random((n, n, n), dtype=np.float32)
    d = (np.clip(1.2 - r, 0, 1) * noise).astype(np.float32)
    g = vdb.FloatGrid()
    g.copyFromArray(d)
    g.name = "density"
    g.gridClass = vdb.GridClass.FOG_VOLUME
    g.transform = vdb.createLinearTransform(voxelSize=0.01)
    vdb.write(os.path.join(out, "big.vdb"), grids=[g])
    with open(os.path.join(out, "big.toml"), "w") as f:
        f.write(SCENE)
    print(f"{out}/big.vdb: {g.activeVoxelCount()} active voxels")


if __name__ == "__main__":
    main()
