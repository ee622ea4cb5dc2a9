#!/usr/bin/env python3
"""smoke64 over a ground quad with a ball in its base, for the packet
kernels with surfaces (benches/README.md, "Packets with surfaces").

  python3 tools/bench/make_cloud_on_ground.py OUT_DIR [--shared DIR]

Writes into OUT_DIR: density_64.raw (copied from the shared bench, the
scene's asset root must hold it), ground.obj, ball.obj and two scenes of
smoke64's camera, film, step and medium with the two meshes:
- ground_far.toml: smoke64's point light (the shadow cache keeps a deep
  shadow map);
- ground_near.toml: the light at the cloud's corner (the map misses, the
  world lattice is kept: the packets' vector path).
Each also as *_clip.toml with clipping planes through the cloud.
"""
import argparse
import math
import os
import shutil

SCENE = """# smoke64 over a ground quad with a ball (tools/bench/make_cloud_on_ground.py)
[camera]
from = [0.0, 0.3, -4.5]
to = [0.0, 0.0, 0.0]
up = [0.0, 1.0, 0.0]
fov = 26.0
{clip}
[film]
width = 256
height = 256
spp = 16

[integrator]
kind = "single"
step = 0.02

[[light]]
kind = "point"
position = {light}
intensity = [30.0, 30.0, 30.0]

[[volume]]
kind = "grid"
min = [-1.0, -1.0, -1.0]
max = [1.0, 1.0, 1.0]
sigma_a = [0.5, 0.5, 0.5]
sigma_s = [2.0, 2.0, 2.0]
le = [0.0, 0.0, 0.0]
phase = {{ kind = "hg", g = 0.3 }}
density = {{ raw = "density_64.raw", dims = [64, 64, 64] }}

[[mesh]]
file = "ground.obj"
material = {{ kind = "diffuse", color = [0.6, 0.55, 0.5] }}

[[mesh]]
file = "ball.obj"
material = {{ kind = "diffuse", color = [0.3, 0.5, 0.8] }}
"""


def sphere_obj(c, r, nu=32, nv=16):
    """A UV sphere as OBJ text."""
    out = []
    for j in range(nv + 1):
        th = math.pi * j / nv
        for i in range(nu):
            ph = 2 * math.pi * i / nu
            p = (c[0] + r * math.sin(th) * math.cos(ph), c[1] + r * math.cos(th),
                 c[2] + r * math.sin(th) * math.sin(ph))
            out.append("v %.6f %.6f %.6f" % p)
    for j in range(nv):
        for i in range(nu):
            a, b = j * nu + i + 1, j * nu + (i + 1) % nu + 1
            out.append("f %d %d %d\nf %d %d %d" % (a, a + nu, b, b, a + nu, b + nu))
    return "\n".join(out) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    here = os.path.dirname(os.path.abspath(__file__))
    ap.add_argument("--shared", default=os.path.join(here, "../../../shared/bench"))
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    shutil.copy(os.path.join(a.shared, "density_64.raw"), a.out)
    # The ground just under the cloud's box, wider than the view.
    ground = "v -6 -0.8 -6\nv 6 -0.8 -6\nv 6 -0.8 6\nv -6 -0.8 6\nf 1 3 2\nf 1 4 3\n"
    with open(os.path.join(a.out, "ground.obj"), "w") as f:
        f.write(ground)
    with open(os.path.join(a.out, "ball.obj"), "w") as f:
        f.write(sphere_obj((0.45, -0.45, -0.4), 0.35))
    lights = {"far": "[2.5, 3.0, -2.0]", "near": "[0.4, 0.6, -0.5]"}
    for name, light in lights.items():
        for suffix, clip in (("", ""), ("_clip", "clip = [3.9, 5.0]")):
            path = os.path.join(a.out, f"ground_{name}{suffix}.toml")
            with open(path, "w") as f:
                f.write(SCENE.format(clip=clip, light=light))
            print(path)


if __name__ == "__main__":
    main()
