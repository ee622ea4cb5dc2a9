#!/opt/murk-venv/bin/python
"""Equal-error benchmark of murk's volpath against Mitsuba 3 (benches/README.md).

  /opt/murk-venv/bin/python tools/bench/bench_volpath.py [--res 128] [--size 96]
      [--mitsuba-spp 1024] [--ref-spp 8192] [--depth 128] [--out DIR]
      [--murk BIN] [--also BIN ...]

A `tools/fixtures/make_cloud.py` cloud (res³, albedo 0.99, HG g = 0.8, σt = 20 at
density 1) under a sun and a constant sky, rendered at equal depth (murk
max_depth N = Mitsuba max_depth N + 1) by both renderers from the same
dense grid (`murk convert` to raw; Mitsuba reads it as a .vol). Errors are
rel-RMSE against a high-spp murk reference (another seed). Mitsuba renders
`--mitsuba-spp` samples; murk then renders the spp that reaches Mitsuba's
error (predicted from a short run by error ∝ 1/√spp, bracketed by steps of
×1.1 and bisected to 1 % of the spp: the fewest spp found that reach it). Both
times are whole-process wall clock and CPU seconds (user + sys; scene
loading included): on a shared host the wall ratio moves with the load,
the CPU ratio far less. murk's
paths/s and tracking steps/s come from `cargo bench --bench volpath` on the
same scene (MURK_BENCH_SCENE). `--also` runs the same equal-error search
for other murk binaries against the same Mitsuba render (an A/B at equal
error without a second Mitsuba run). The files of an earlier run in
`--out` (grid, reference) are reused. Nothing here is written into the
repo."""
import argparse
import json
import math
import os
import subprocess
import sys
import time

import numpy as np
import OpenEXR

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

MITSUBA = r"""
import sys, time
import mitsuba as mi
mi.set_variant("scalar_rgb")
spp, out, w, vol, depth = int(sys.argv[1]), sys.argv[2], int(sys.argv[3]), sys.argv[4], int(sys.argv[5])
T = mi.ScalarTransform4f
scene = mi.load_dict({
    "type": "scene",
    "integrator": {"type": "volpath", "max_depth": depth},
    "sensor": {"type": "perspective", "fov": 36, "fov_axis": "smaller",
               "to_world": T().look_at(origin=[0.0, 0.25, -3.6], target=[0, 0, 0], up=[0, 1, 0]),
               "film": {"type": "hdrfilm", "width": w, "height": w,
                        "rfilter": {"type": "box"}, "pixel_format": "rgb"},
               "sampler": {"type": "independent", "sample_count": spp}},
    "cloud": {"type": "cube", "bsdf": {"type": "null"},
              "interior": {"type": "heterogeneous",
                           "albedo": {"type": "rgb", "value": [0.99, 0.99, 0.99]},
                           "sigma_t": {"type": "gridvolume", "filename": vol,
                                       "to_world": T().translate([-1, -1, -1]).scale(2)},
                           "scale": 20.0, "phase": {"type": "hg", "g": 0.8}}},
    "sun": {"type": "directional", "direction": [-0.4, -0.6, 0.7],
            "irradiance": {"type": "rgb", "value": [3.0, 2.9, 2.7]}},
    "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [0.12, 0.16, 0.25]}},
})
mi.Bitmap(mi.render(scene)).write(out)
"""

SCENE = """[camera]
from = [0.0, 0.25, -3.6]
to = [0, 0, 0]
fov = 36
handedness = "right"
[film]
width = {size}
height = {size}
[integrator]
kind = "volpath"
max_depth = {depth}
[[volume]]
kind = "grid"
density = {{ raw = "{raw}" }}
sigma_a = [0.2, 0.2, 0.2]
sigma_s = [19.8, 19.8, 19.8]
phase = {{ kind = "hg", g = 0.8 }}
[[light]]
kind = "distant"
direction = [-0.4, -0.6, 0.7]
L = [3.0, 2.9, 2.7]
[[light]]
kind = "environment"
radiance = [0.12, 0.16, 0.25]
"""


def rgb(path):
    ch = OpenEXR.File(path).channels()
    a = ch["RGBA"].pixels if "RGBA" in ch else ch["RGB"].pixels
    return a[:, :, :3].astype(np.float64)


def rel_rmse(a, ref):
    return float(np.sqrt(((a - ref) ** 2).mean()) / ref.mean())


def timed(cmd):
    """Wall and CPU seconds (user + sys of the process and its children)."""
    t = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, ru = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        raise subprocess.CalledProcessError(p.returncode, cmd)
    return time.perf_counter() - t, ru.ru_utime + ru.ru_stime


def write_vol(raw, meta, out):
    nx, ny, nz = meta["dims"]
    d = np.fromfile(raw, dtype="<f4")
    lo, hi = meta.get("min", [-1, -1, -1]), meta.get("max", [1, 1, 1])
    with open(out, "wb") as f:
        f.write(b"VOL" + bytes([3]))
        f.write(np.array([1, nx, ny, nz, 1], dtype="<i4").tobytes())
        f.write(np.array(list(lo) + list(hi), dtype="<f4").tobytes())
        f.write(d.tobytes())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--res", type=int, default=128)
    ap.add_argument("--size", type=int, default=96)
    ap.add_argument("--mitsuba-spp", type=int, default=1024)
    ap.add_argument("--ref-spp", type=int, default=8192)
    ap.add_argument("--depth", type=int, default=128)
    ap.add_argument("--murk", default=os.path.join(ROOT, "target/release/murk"))
    ap.add_argument("--also", action="append", default=[], help="another murk binary to compare")
    ap.add_argument("--out", default="/tmp/murk-bench-volpath")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    j = lambda n: os.path.join(a.out, n)
    vdb, raw, vol = j(f"cloud{a.res}.vdb"), j(f"cloud{a.res}.raw"), j(f"cloud{a.res}.vol")
    if not os.path.exists(vdb):
        subprocess.run(["/usr/bin/python3", os.path.join(ROOT, "tools/fixtures/make_cloud.py"), vdb,
                        "--res", str(a.res)], check=True)
    if not os.path.exists(raw):
        subprocess.run([a.murk, "convert", vdb, raw], check=True, stdout=subprocess.DEVNULL)
    with open(raw + ".json") as f:
        write_vol(raw, json.load(f), vol)
    scene = j("cloud.toml")
    with open(scene, "w") as f:
        f.write(SCENE.format(size=a.size, depth=a.depth, raw=raw))
    script = j("mitsuba_cloud.py")
    with open(script, "w") as f:
        f.write(MITSUBA)

    ref = j(f"ref_{a.size}_{a.ref_spp}_{a.depth}.exr")
    if not os.path.exists(ref):
        print(f"reference: murk {a.ref_spp} spp ...", flush=True)
        t, c = timed([a.murk, "render", scene, "-o", ref, "--spp", str(a.ref_spp), "--seed", "99"])
        print(f"  {t:.1f} s ({c:.1f} CPU s)")
    r = rgb(ref)

    mi_out = j("mitsuba.exr")
    t_mi, c_mi = timed([sys.executable, script, str(a.mitsuba_spp), mi_out, str(a.size), vol, str(a.depth + 1)])
    e_mi = rel_rmse(rgb(mi_out), r)
    mean_ratio = rgb(mi_out).mean() / r.mean()
    print(f"mitsuba {a.mitsuba_spp} spp: {t_mi:.1f} s ({c_mi:.1f} CPU s), rel-RMSE {e_mi * 100:.3f} %, mean / ref {mean_ratio:.4f}")

    def equal_error(murk, tag):
        def murk_at(spp):
            out = j(f"murk{tag}_{spp}.exr")
            t, c = timed([murk, "render", scene, "-o", out, "--spp", str(spp), "--seed", "1"])
            return t, c, rel_rmse(rgb(out), r), rgb(out).mean() / r.mean()

        probe = max(16, a.mitsuba_spp // 8)
        t, c, e, m = murk_at(probe)
        print(f"{murk}: {probe} spp: {t:.1f} s ({c:.1f} CPU s), rel-RMSE {e * 100:.3f} %, mean / ref {m:.4f}")
        runs = {}

        def at(spp):
            if spp not in runs:
                runs[spp] = murk_at(spp)
                t, c, e, m = runs[spp]
                print(f"{murk}: {spp} spp: {t:.1f} s ({c:.1f} CPU s), rel-RMSE {e * 100:.3f} %, mean / ref {m:.4f}")
            return runs[spp][2] <= e_mi

        # Bracket the crossing by steps of x1.1 from the prediction, then
        # bisect it to 1 % of the spp: the first spp that reaches Mitsuba's
        # error, not one up to 10 % past it.
        hi = max(1, math.ceil(probe * (e / e_mi) ** 2))
        lo = 0
        if at(hi):
            while hi > 1:
                lo = max(1, math.floor(hi / 1.1))
                if not at(lo):
                    break
                hi, lo = lo, 0
        else:
            while True:
                lo, hi = hi, math.ceil(hi * 1.1)
                if at(hi):
                    break
        while hi - lo > max(1, hi // 100):
            mid = (lo + hi) // 2
            if at(mid):
                hi = mid
            else:
                lo = mid
        spp = hi
        t, c, e, m = runs[spp]
        miss = f"; {lo} spp misses it ({runs[lo][2] * 100:.3f} %)" if lo in runs else ""
        print(f"\nequal error ({e_mi * 100:.3f} %): {murk} {spp} spp in {t:.1f} s, "
              f"Mitsuba 3 scalar_rgb {a.mitsuba_spp} spp in {t_mi:.1f} s: {t_mi / t:.2f}x wall; "
              f"CPU {c:.1f} s against {c_mi:.1f} s: {c_mi / c:.2f}x{miss}\n")

    equal_error(a.murk, "")
    for k, other in enumerate(a.also):
        equal_error(other, f"_also{k}")
    print("paths/s and steps/s: MURK_BENCH_SCENE=" + scene + " cargo bench --bench volpath")


if __name__ == "__main__":
    main()
