#!/usr/bin/python3
"""Write a small procedural explosion as a multi-grid OpenVDB file, with the
real OpenVDB library (Debian's python3-openvdb), as a pyro solver exports it:

  /usr/bin/python3 tools/make_explosion.py [OUT.vdb] [--res 40] [--seed 3]

(default OUT: fixtures/vdb/explosion.vdb, the golden fixture that
fixtures/scenes/golden_explosion.toml renders). Grids, all fog volumes over
the world box [-1, 1]^3 (voxel size 2/res, voxel centres at s*(i + 1/2) - 1):

  density      smoke: a turbulent ball rising into a mushroom cap, ~0..1
  temperature  kelvin: ~2600 K in the core, cooling to 0 (ambient, inactive)
               through the smoke's edge, hottest low and in the middle
  flame        0..1 where the gas burns (temperature above 700 K)
  vel          vec3, half resolution: the outward and upward flow (murk
               lists it and renders without it)
  Cd           vec3 colour where there is smoke, stored as half floats (as
               Houdini writes colour): rust-orange soot low in the stem,
               turning blue-violet up in the cap, in [0.15, 0.95]
               (fixtures/scenes/golden_colour_smoke.toml tints with it)

Deterministic values for a seed (numpy's PCG64 noise lattices); each write
gets a new file UUID, as every OpenVDB write does. Zero voxels stay inactive,
so memory follows the ball, not the box."""
import argparse
import os
import sys

import numpy as np
import pyopenvdb as vdb

from make_cloud import value_noise  # tools/make_cloud.py, beside this file

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")


def smoothstep(e0, e1, x):
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def explosion(res, seed):
    rng = np.random.default_rng(seed)
    c = (np.arange(res, dtype=np.float32) + 0.5) * (2.0 / res) - 1.0
    x, y, z = c.reshape(res, 1, 1), c.reshape(1, res, 1), c.reshape(1, 1, res)
    n = np.zeros((res, res, res), dtype=np.float32)
    for cells, amp in ((3, 0.5), (7, 0.3), (15, 0.2)):
        n += amp * value_noise(res, cells, rng)
    # A cap (wide, high) over a stem (narrow, low): the mushroom of a blast.
    cap = np.sqrt((x / 0.75) ** 2 + ((y - 0.2) / 0.5) ** 2 + (z / 0.75) ** 2)
    stem = np.sqrt((x / 0.3) ** 2 + ((y + 0.45) / 0.5) ** 2 + (z / 0.3) ** 2)
    r = np.minimum(cap, stem)
    shell = 1.0 + 0.8 * (n - 0.5) - r
    density = np.clip(shell * 2.5, 0.0, 1.0)
    # Heat: a hot core inside the cap, below its centre, fading outwards;
    # noise breaks it into licks of flame.
    core = np.sqrt((x / 0.45) ** 2 + ((y - 0.05) / 0.35) ** 2 + (z / 0.45) ** 2)
    heat = smoothstep(1.3, 0.0, core + 1.6 * (n - 0.5))
    temperature = np.where(density > 0.0, 2600.0 * heat, 0.0).astype(np.float32)
    flame = smoothstep(700.0, 2200.0, temperature).astype(np.float32)
    # Velocity, half resolution: radial from the core plus buoyant lift.
    h = res // 2
    ch = (np.arange(h, dtype=np.float32) + 0.5) * (2.0 / h) - 1.0
    X, Y, Z = np.meshgrid(ch, ch, ch, indexing="ij")
    lift = 1.5 * np.exp(-(X**2 + Z**2) / 0.2)
    vel = np.stack([2.0 * X, 2.0 * Y + lift, 2.0 * Z], axis=-1).astype(np.float32)
    d_half = density[::2, ::2, ::2]
    vel[d_half <= 0.0] = 0.0
    # Colour: a blend from low to high, broken up by the same noise (no new
    # random draws: the other grids stay exactly as they were).
    u = smoothstep(-0.5, 0.5, y + 0.6 * (n - 0.5))[..., None]
    low = np.array([0.95, 0.45, 0.15], dtype=np.float32)
    high = np.array([0.25, 0.35, 0.9], dtype=np.float32)
    cd = (low * (1.0 - u) + high * u).astype(np.float32)
    cd[density <= 0.0] = 0.0
    return density.astype(np.float32), temperature, flame, vel, cd


def float_grid(name, values, res):
    g = vdb.FloatGrid(0.0)
    g.copyFromArray(values, ijk=(0, 0, 0), tolerance=0.0)
    g.name = name
    g.gridClass = vdb.GridClass.FOG_VOLUME
    g.transform = transform(2.0 / res)
    return g


def transform(s):
    # Voxel (i, j, k)'s centre at s*(i + 1/2) - 1 on each axis.
    o = -1.0 + 0.5 * s
    return vdb.createLinearTransform([[s, 0, 0, 0], [0, s, 0, 0], [0, 0, s, 0], [o, o, o, 1]])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out", nargs="?", default=os.path.join(ROOT, "fixtures", "vdb", "explosion.vdb"))
    ap.add_argument("--res", type=int, default=40)
    ap.add_argument("--seed", type=int, default=3)
    a = ap.parse_args()
    if a.res < 4 or a.res % 2:
        sys.exit("--res must be even and >= 4")
    density, temperature, flame, vel, cd = explosion(a.res, a.seed)
    grids = [
        float_grid("density", density, a.res),
        float_grid("temperature", temperature, a.res),
        float_grid("flame", flame, a.res),
    ]
    v = vdb.Vec3SGrid()
    v.copyFromArray(vel, ijk=(0, 0, 0), tolerance=(0.0, 0.0, 0.0))
    v.name = "vel"
    v.gridClass = vdb.GridClass.UNKNOWN
    v.transform = transform(4.0 / a.res)
    grids.append(v)
    c = vdb.Vec3SGrid()
    c.copyFromArray(cd, ijk=(0, 0, 0), tolerance=(0.0, 0.0, 0.0))
    c.name = "Cd"
    c.gridClass = vdb.GridClass.UNKNOWN
    c.transform = transform(2.0 / a.res)
    c.saveFloatAsHalf = True
    grids.append(c)
    vdb.write(a.out, grids=grids)
    for g in grids:
        print(f"{a.out}: {g.name}: {g.activeVoxelCount()} active voxels, "
              f"values {g.evalMinMax()}")


if __name__ == "__main__":
    main()
