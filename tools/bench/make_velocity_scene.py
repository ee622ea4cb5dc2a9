#!/usr/bin/python3
"""The velocity-blur benchmark's single-scattering scenes (benches/README.md,
"Velocity blur").

  /usr/bin/python3 tools/bench/make_velocity_scene.py OUT_DIR [--res 64] [--vel 12]

Writes OUT_DIR/cloud64.vdb (tools/fixtures/make_cloud.py: a res³ cloud over
[-1, 1]³ with a `vel` grid turning it about y and drifting it along x) and
two scene files reading it: OUT_DIR/ss64.toml (128², 4 spp) and
OUT_DIR/ss64s.toml (64², 1 spp, for callgrind). Both: the direct render's
framing camera (front view, fov 40: the box's bounding sphere fills the
shorter axis), one distant light, σa 1, σs 6, isotropic, single scattering,
shadow_cache = false (every shadow ray marched). Blur them with
`--shutter -0.25,0.25`. Needs numpy and pyopenvdb (Debian's python3-openvdb).
"""
import argparse
import math
import os
import subprocess
import sys

SCENE = """# The velocity-blur benchmark (benches/README.md, "Velocity blur"),
# written by tools/bench/make_velocity_scene.py.
[camera]
from = [0, 0, {dist:.6f}]
to = [0, 0, 0]
up = [0, 1, 0]
fov = 40

[film]
width = {px}
height = {px}
spp = {spp}

[integrator]
kind = "single"
shadow_cache = false

[[light]]
kind = "distant"
direction = [-0.5, -1.0, -0.4]
L = [3, 3, 3]

[[volume]]
kind = "grid"
density = {{ vdb = "{vdb}" }}
sigma_a = [1, 1, 1]
sigma_s = [6, 6, 6]
"""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out_dir")
    ap.add_argument("--res", type=int, default=64)
    ap.add_argument("--vel", type=float, default=12.0)
    a = ap.parse_args()
    os.makedirs(a.out_dir, exist_ok=True)
    name = f"cloud{a.res}.vdb"
    here = os.path.dirname(os.path.abspath(__file__))
    make = os.path.join(here, "..", "fixtures", "make_cloud.py")
    vdb = os.path.join(a.out_dir, name)
    cmd = [sys.executable, make, vdb, "--res", str(a.res), "--vel", str(a.vel)]
    subprocess.run(cmd, check=True)
    # The direct render's framing of [-1, 1]³ (camera/framing.rs): r / sin(fov/2).
    dist = math.sqrt(3.0) / math.sin(math.radians(20.0))
    for stem, px, spp in (("ss64", 128, 4), ("ss64s", 64, 1)):
        path = os.path.join(a.out_dir, f"{stem}.toml")
        with open(path, "w") as f:
            f.write(SCENE.format(dist=dist, px=px, spp=spp, vdb=name))
        print(path)


if __name__ == "__main__":
    main()
