#!/usr/bin/python3
"""Write a dense procedural cloud as an OpenVDB file, with the real OpenVDB
library (Debian's python3-openvdb), for benchmarks (nothing here is committed
output: run it into /tmp).

  /usr/bin/python3 tools/make_cloud.py OUT.vdb [--res 300] [--seed 1] [--half]

A res³ float fog volume named `density` over the world box [-1, 1]³ (voxel
size 2/res, voxel centres at s·(i + ½) − 1): a soft ellipsoidal cloud whose
edge is broken up by three octaves of smooth value noise, with a thin, varying
haze everywhere, so every voxel is active and stored in a leaf (300³ gives 27.0 M active voxels,
the issue's "dense production cloud"). Densities peak near 1.

Deterministic for a seed: numpy's PCG64 fills the noise lattices."""
import argparse
import sys

import numpy as np
import pyopenvdb as vdb


def value_noise(res, cells, rng):
    """Smooth value noise on a res³ grid: a (cells+1)³ random lattice,
    interpolated with smoothstep weights along each axis."""
    lattice = rng.random((cells + 1,) * 3, dtype=np.float32)
    t = (np.arange(res, dtype=np.float32) + 0.5) * (cells / res)
    i = np.minimum(t.astype(np.int64), cells - 1)
    f = t - i
    w = f * f * (3.0 - 2.0 * f)
    out = lattice
    # Separable: interpolate axis 0, then 1, then 2.
    for axis in range(3):
        a = np.take(out, i, axis=axis)
        b = np.take(out, i + 1, axis=axis)
        shape = [1, 1, 1]
        shape[axis] = res
        ww = w.reshape(shape)
        out = a + (b - a) * ww
    return out.astype(np.float32)


def cloud(res, seed):
    rng = np.random.default_rng(seed)
    c = (np.arange(res, dtype=np.float32) + 0.5) * (2.0 / res) - 1.0
    x = c.reshape(res, 1, 1)
    y = c.reshape(1, res, 1)
    z = c.reshape(1, 1, res)
    # Ellipsoid distance: 0 at the centre, 1 on a squashed cumulus shell.
    r = np.sqrt((x / 0.85) ** 2 + ((y + 0.1) / 0.6) ** 2 + (z / 0.8) ** 2)
    n = np.zeros((res, res, res), dtype=np.float32)
    for cells, amp in ((4, 0.5), (9, 0.3), (21, 0.2)):
        n += amp * value_noise(res, cells, rng)
    # Noise pushes the shell in and out by up to ±0.35.
    shell = 1.0 + 0.7 * (n - 0.5) - r
    d = np.clip(shell * 3.0, 0.0, 1.0)
    # The haze varies too (0.005–0.025): no block is constant, so OpenVDB
    # keeps every voxel in a leaf, as a simulated cloud's grid does.
    return np.maximum(d, 0.005 + 0.02 * n).astype(np.float32)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--res", type=int, default=300)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--half", action="store_true", help="store as half floats")
    a = ap.parse_args()
    if a.res < 2:
        sys.exit("--res must be >= 2")
    d = cloud(a.res, a.seed)
    g = vdb.FloatGrid(0.0)
    g.copyFromArray(d, ijk=(0, 0, 0), tolerance=0.0)
    g.name = "density"
    g.gridClass = vdb.GridClass.FOG_VOLUME
    s = 2.0 / a.res
    g.transform = vdb.createLinearTransform(
        [[s, 0, 0, 0], [0, s, 0, 0], [0, 0, s, 0], [-1.0 + 0.5 * s, -1.0 + 0.5 * s, -1.0 + 0.5 * s, 1]]
    )
    g.saveFloatAsHalf = a.half
    vdb.write(a.out, grids=[g])
    print(f"{a.out}: {a.res}^3, {g.activeVoxelCount()} active voxels, "
          f"memUsage {g.memUsage()} bytes")


if __name__ == "__main__":
    main()
