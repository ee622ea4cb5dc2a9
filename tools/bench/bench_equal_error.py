#!/opt/murk-venv/bin/python
"""Equal-error benchmarks of murk (README, "Benchmarks"). Prints tables; no
assertions. Needs the OpenEXR Python package (the peer venv) and a release
build (`cargo build --release`).

  $MURK_PY tools/bench/bench_equal_error.py smoke [--pbrt PBRT] # ../shared/bench/smoke64.toml vs pbrt-v2 (--handedness left)
  $MURK_PY tools/bench/bench_equal_error.py atmosphere # benches/scenes/atmosphere_point.toml
  $MURK_PY tools/bench/bench_equal_error.py cloud [--vdb /tmp/cloud300.vdb]
  $MURK_PY tools/bench/bench_equal_error.py bias       # shadow-cache bias vs exact shadow rays
  $MURK_PY tools/bench/bench_equal_error.py prod --pbrt PBRT [--prod-dir DIR] # the production asset vs pbrt-v2
  $MURK_PY tools/bench/bench_equal_error.py prod --reuse-pbrt [--pbrt-times WALL,CPU] # the same, pbrt-v2 not rerun

Error is rel-RMSE: the RMSE of the beauty's RGB against a reference over the
reference's mean. For each variant (sampler × shadow cache) the script finds
the smallest spp whose error at seed 0 is at most the target, then times the
whole `murk render` process at that spp on 1 and 2 threads (median of
--runs). Wall-clock figures depend on the machine's load: say so with them.
"""
import argparse
import json
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import OpenEXR

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHARED = os.path.join(ROOT, "..", "shared", "bench")
MURK = os.path.join(ROOT, "target", "release", "murk")

VARIANTS = [
    ("independent, exact shadows", "independent", False),
    ("stratified, exact shadows", "stratified", False),
    ("stratified + shadow cache (default)", "stratified", True),
]


def rgb(path):
    ch = OpenEXR.File(path).channels()
    if "RGBA" in ch:
        return np.asarray(ch["RGBA"].pixels, dtype=np.float64)[..., :3]
    return np.stack([np.asarray(ch[c].pixels, dtype=np.float64) for c in "RGB"], -1)


def rel_rmse(a, ref):
    return float(np.sqrt(np.mean((a - ref) ** 2)) / np.mean(ref))


def variant_scene(src, dst, sets):
    """Copy scene `src` to `dst` with `key = value` lines set per table
    (`sets`: {table: {key: value}}), relative file paths made absolute."""
    base = os.path.dirname(os.path.abspath(src))
    out, table, pending = [], None, {t: dict(kv) for t, kv in sets.items()}

    def flush():
        for k, v in pending.pop(table, {}).items():
            out.append(f"{k} = {v}")

    for line in open(src).read().splitlines():
        m = re.match(r"^\[\[?(\w+)\]\]?\s*$", line)
        if m:
            flush()
            table = m.group(1)
        key = re.match(r"^(\w+)\s*=", line)
        if key and table in pending and key.group(1) in pending[table]:
            continue
        line = re.sub(
            r'((?:raw|vdb|file)\s*=\s*)"([^"/][^"]*)"',
            lambda m: m.group(1) + '"' + os.path.normpath(os.path.join(base, m.group(2))) + '"',
            line,
        )
        out.append(line)
    flush()
    for t, kv in pending.items():
        out.append(f"[{t}]")
        out.extend(f"{k} = {v}" for k, v in kv.items())
    open(dst, "w").write("\n".join(out) + "\n")


# The variant scenes live in a temp folder and name their grids by absolute
# path: widen the asset root to where those grids are.
ASSET_ROOTS = [f for d in (SHARED, os.path.join(ROOT, "fixtures")) if os.path.isdir(d) for f in ("--asset-root", d)]

# Extra `murk render` flags of the scene being measured (smoke64: pbrt's
# left-handed camera, as its pbrt-v2 reference was rendered).
FLAGS = []


def render(scene, out, spp, threads=2, seed=0):
    """Run `murk render`; returns (wall seconds, CPU seconds)."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(
        [MURK, "render", scene, "-o", out, "--spp", str(spp), "--threads", str(threads), "--seed", str(seed)]
        + FLAGS
        + ASSET_ROOTS,
        check=True,
        stderr=subprocess.DEVNULL,
    )
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def spp_for(scene, ref, target, tmp, max_spp=256):
    """The smallest spp whose seed-0 error is at most `target`, and that error."""
    cache = {}

    def err(n):
        if n not in cache:
            out = os.path.join(tmp, f"e{n}.exr")
            render(scene, out, n)
            cache[n] = rel_rmse(rgb(out), ref)
        return cache[n]

    # Double until below, then bisect (error falls with spp, up to noise).
    hi = 1
    while err(hi) > target:
        if hi >= max_spp:
            return None, err(hi)
        hi *= 2
    lo = hi // 2
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if err(mid) <= target:
            hi = mid
        else:
            lo = mid
    return hi, err(hi)


def table(title, scene, ref, target, runs, variants=VARIANTS, baseline=None):
    print(f"\n## {title}\ntarget error {100 * target:.3f} % (rel-RMSE)\n")
    print("| variant | spp | error | 1 thread: wall (CPU) | 2 threads: wall (CPU) |")
    print("| --- | --- | --- | --- | --- |")
    if baseline:
        print(baseline)
    with tempfile.TemporaryDirectory() as tmp:
        for name, sampler, cache in variants:
            sc = os.path.join(tmp, "scene.toml")
            sets = {} if sampler is None else {"film": {"sampler": f'"{sampler}"'}, "integrator": {"shadow_cache": str(cache).lower()}}
            variant_scene(scene, sc, sets)
            n, e = spp_for(sc, ref, target, tmp)
            if n is None:
                print(f"| {name} | > 256 | {100 * e:.3f} % | | |")
                continue
            cells = []
            for threads in (1, 2):
                t = [render(sc, os.path.join(tmp, "t.exr"), n, threads) for _ in range(runs)]
                wall = statistics.median(x[0] for x in t)
                cpu = statistics.median(x[1] for x in t)
                cells.append(f"{wall:.2f} s ({cpu:.2f} s)")
            print(f"| {name} | {n} | {100 * e:.3f} % | {cells[0]} | {cells[1]} |")
            sys.stdout.flush()


def pbrt_v2_scene(path, image, spp=16):
    """smoke64.toml as a pbrt-v2 scene (the scene ../shared/bench/README.md
    timed): pbrt's LookAt is left-handed, as `--handedness left`; its
    VolumeGridDensity indexes x fastest, as the raw file."""
    vals = np.fromfile(os.path.join(SHARED, "density_64.raw"), dtype="<f4")
    assert vals.size == 64**3
    # %.9g round-trips float32.
    dens = "\n".join(" ".join("%.9g" % v for v in vals[i : i + 64]) for i in range(0, vals.size, 64))
    open(path, "w").write(
        f"""LookAt 0 0.3 -4.5  0 0 0  0 1 0
Camera "perspective" "float fov" [26]
Film "image" "integer xresolution" [256] "integer yresolution" [256] "string filename" ["{image}"]
Sampler "lowdiscrepancy" "integer pixelsamples" [{spp}]
VolumeIntegrator "single" "float stepsize" [0.02]
WorldBegin
LightSource "point" "point from" [2.5 3 -2] "color I" [30 30 30]
Volume "volumegrid" "point p0" [-1 -1 -1] "point p1" [1 1 1]
  "integer nx" [64] "integer ny" [64] "integer nz" [64]
  "color sigma_a" [0.5 0.5 0.5] "color sigma_s" [2 2 2] "float g" [0.3] "color Le" [0 0 0]
  "float density" [
{dens}
]
WorldEnd
"""
    )


def time_pbrt(pbrt, scene, cores, runs, cwd):
    """Median (wall, CPU) seconds of `runs` pbrt-v2 renders of `scene` on
    `cores` cores (CPU: user + sys of the process)."""
    t = []
    for _ in range(runs):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([pbrt, "--quiet", "--ncores", str(cores), scene], check=True, cwd=cwd,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t.append((time.perf_counter() - t0, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)))
    return statistics.median(x[0] for x in t), statistics.median(x[1] for x in t)


def pbrt_v2_row(pbrt, ref, runs):
    """Times a pbrt-v2 binary built elsewhere (never by this script) on the
    smoke64 scene at 16 spp, 1 and 2 cores; its error against `ref`."""
    with tempfile.TemporaryDirectory() as tmp:
        # PFM: a pbrt-v2 built without OpenEXR writes it (benches/README.md).
        sc, pfm = os.path.join(tmp, "smoke64.pbrt"), os.path.join(tmp, "smoke64.pfm")
        pbrt_v2_scene(sc, pfm)
        cells = []
        for cores in (1, 2):
            wall, cpu = time_pbrt(pbrt, sc, cores, runs, tmp)
            cells.append(f"{wall:.2f} s ({cpu:.2f} s)")
        e = rel_rmse(read_pfm(pfm), ref)
    return f"| pbrt-v2 `lowdiscrepancy`, timed here | 16 | {100 * e:.3f} % | {cells[0]} | {cells[1]} |"


def smoke(a):
    scene = os.path.join(SHARED, "smoke64.toml")
    ref = rgb(os.path.join(SHARED, "smoke64_pbrt_v2_ref64_step01.exr"))
    baseline = "| pbrt-v2 `lowdiscrepancy` (../shared/bench/README.md, another machine) | 16 | 0.490 % | 36.5 s | 18.5 s |"
    if a.pbrt:
        baseline += "\n" + pbrt_v2_row(a.pbrt, ref, a.runs)
    table(
        "smoke64 against pbrt-v2's 64-spp, half-step reference",
        scene,
        ref,
        0.0049,
        a.runs,
        baseline=baseline,
    )


def reference(scene, out, spp, tmp):
    """A murk reference: stratified, exact shadows, half the step, `spp`."""
    text = open(scene).read()
    step = float(re.search(r"^step\s*=\s*([0-9.eE+-]+)", text, re.M).group(1))
    sc = os.path.join(tmp, "ref.toml")
    variant_scene(
        scene,
        sc,
        {
            "film": {"sampler": '"stratified"'},
            "integrator": {"shadow_cache": "false", "step": repr(step / 2), "shadow_step": repr(2 * step)},
        },
    )
    render(sc, out, spp)
    return rgb(out)


def atmosphere(a):
    scene = os.path.join(ROOT, "benches", "scenes", "atmosphere_point.toml")
    with tempfile.TemporaryDirectory() as tmp:
        ref = reference(scene, os.path.join(tmp, "ref.exr"), a.ref_spp, tmp)
        sc = os.path.join(tmp, "ind.toml")
        variant_scene(scene, sc, {"film": {"sampler": '"independent"'}})
        render(sc, os.path.join(tmp, "ind.exr"), 16)
        target = rel_rmse(rgb(os.path.join(tmp, "ind.exr")), ref)
    table(
        f"exponential atmosphere, point light, against a {a.ref_spp}-spp half-step murk render; target: murk-independent at 16 spp",
        scene,
        ref,
        target,
        a.runs,
        variants=VARIANTS[:2],
    )


def cloud_scene(vdb, path, size, cache):
    open(path, "w").write(
        f"""[camera]
from = [0.0, 0.4, -3.8]
to = [0.0, 0.0, 0.0]
fov = 38
[film]
width = {size}
height = {size}
spp = 16
[integrator]
kind = "single"
step = 0.006667
shadow_cache = {str(cache).lower()}
[[light]]
kind = "point"
position = [-2.6, 3.4, -2.2]
intensity = [300.0, 300.0, 300.0]
[[volume]]
kind = "grid"
density = {{ vdb = "{os.path.abspath(vdb)}", grid = "density" }}
sigma_a = [0.4, 0.4, 0.4]
sigma_s = [4.0, 4.0, 4.0]
phase = {{ kind = "hg", g = 0.3 }}
"""
    )


def vdb_root(vdb):
    """Widen the asset root to the cloud's folder (it lives under /tmp)."""
    d = os.path.dirname(os.path.abspath(vdb))
    if d not in ASSET_ROOTS:
        ASSET_ROOTS.extend(["--asset-root", d])


def cloud(a):
    vdb_root(a.vdb)
    if not os.path.exists(a.vdb):
        subprocess.run(["/usr/bin/python3", os.path.join(ROOT, "tools", "fixtures", "make_cloud.py"), a.vdb], check=True)
    print(f"\n## dense cloud ({a.vdb}), single scattering, {a.size}², 16 spp, 2 threads\n")
    print("| shadows | wall | CPU |")
    print("| --- | --- | --- |")
    with tempfile.TemporaryDirectory() as tmp:
        for cache in (True, False) if a.exact else (True,):
            sc = os.path.join(tmp, "cloud.toml")
            cloud_scene(a.vdb, sc, a.size, cache)
            wall, cpu = render(sc, os.path.join(tmp, "c.exr"), 16, 2)
            print(f"| {'cache' if cache else 'exact'} | {wall:.1f} s | {cpu:.1f} s |")
            sys.stdout.flush()


def bias(a):
    """Shadow-cache bias: rel-RMSE between a cached and an exact render at
    the same seed and spp (their camera samples are equal, so what differs
    is the cache's bias plus the exact rays' shadow-offset noise: an upper
    bound), against the 16-spp noise of the cached render (two seeds'
    difference over √2; it lacks the shadow-offset noise, so it is the
    smaller, stricter noise)."""
    print("\n## shadow-cache bias against exact shadow rays\n")
    print("| scene | spp | bias (cache vs exact) | 16-spp noise | bias / noise |")
    print("| --- | --- | --- | --- | --- |")
    vdb_root(a.vdb)
    with tempfile.TemporaryDirectory() as tmp:
        scenes = [("smoke64", os.path.join(SHARED, "smoke64.toml"), 64)]
        if os.path.exists(a.vdb):
            cloud_scene(a.vdb, os.path.join(tmp, "cloud.toml"), a.bias_size, True)
            scenes.append((f"cloud, {a.bias_size}²", os.path.join(tmp, "cloud.toml"), 16))
        for name, scene, spp in scenes:
            img = {}
            for cache, seed, n in ((False, 0, spp), (True, 0, spp), (True, 0, 16), (True, 1, 16)):
                if (cache, seed, n) in img:
                    continue
                sc = os.path.join(tmp, "b.toml")
                variant_scene(scene, sc, {"integrator": {"shadow_cache": str(cache).lower()}})
                out = os.path.join(tmp, "b.exr")
                render(sc, out, n, 2, seed)
                img[(cache, seed, n)] = rgb(out)
            b = rel_rmse(img[(True, 0, spp)], img[(False, 0, spp)])
            noise = rel_rmse(img[(True, 1, 16)], img[(True, 0, 16)]) / np.sqrt(2)
            print(f"| {name} | {spp} | {100 * b:.4f} % | {100 * noise:.4f} % | {b / noise:.2f} |")
            sys.stdout.flush()


def pbrt_v2_prod_scene(scene, raw, path, out, spp=16):
    """The production asset's scene file (`make_production_vdb.py`) as a
    pbrt-v2 scene: its density dense (`murk convert` to raw, padded by a
    zero voxel so pbrt's clamped lookups fall to 0 past the active voxels
    as murk's do), the same camera, lights, coefficients and step (pbrt-v2's
    shadow rays march at 4× it: murk's default of 2 voxels), a box filter,
    no background (pbrt-v2 has no camera-only one). pbrt's LookAt is
    left-handed: its image is murk's mirrored in x."""
    import json
    import tomllib

    sc = tomllib.load(open(scene, "rb"))
    meta = json.load(open(raw + ".json"))
    nx, ny, nz = meta["dims"]
    d = np.fromfile(raw, dtype="<f4").reshape(nz, ny, nx)
    d = np.pad(d, 1)
    lo, hi = np.array(meta["min"]), np.array(meta["max"])
    v = (hi - lo) / np.array([nx, ny, nz])
    lo, hi = lo - v, hi + v
    cam, vol = sc["camera"], sc["volume"][0]
    step = float(v.min()) / 2
    lights = []
    for li in sc["light"]:
        if li["kind"] == "distant":
            t = li["direction"]
            lights.append(
                f'LightSource "distant" "point from" [0 0 0] "point to" [{t[0]} {t[1]} {t[2]}] '
                f'"color L" [{" ".join(map(str, li["L"]))}]'
            )
        else:
            q = li["position"]
            lights.append(
                f'LightSource "point" "point from" [{q[0]} {q[1]} {q[2]}] '
                f'"color I" [{" ".join(map(str, li["intensity"]))}]'
            )
    f, t = cam["from"], cam["to"]
    ph = vol["phase"]
    with open(path, "w") as o:
        o.write(
            f"""LookAt {f[0]} {f[1]} {f[2]}  {t[0]} {t[1]} {t[2]}  0 1 0
Camera "perspective" "float fov" [{cam["fov"]}]
Film "image" "integer xresolution" [{sc["film"]["width"]}] "integer yresolution" [{sc["film"]["height"]}] "string filename" ["{out}"]
PixelFilter "box"
Sampler "lowdiscrepancy" "integer pixelsamples" [{spp}]
VolumeIntegrator "single" "float stepsize" [{step:.9g}]
WorldBegin
{chr(10).join(lights)}
Volume "volumegrid" "point p0" [{lo[0]:.9g} {lo[1]:.9g} {lo[2]:.9g}] "point p1" [{hi[0]:.9g} {hi[1]:.9g} {hi[2]:.9g}]
  "integer nx" [{nx + 2}] "integer ny" [{ny + 2}] "integer nz" [{nz + 2}]
  "color sigma_a" [{" ".join(map(str, vol["sigma_a"]))}] "color sigma_s" [{" ".join(map(str, vol["sigma_s"]))}]
  "float g" [{ph.get("g", 0.0)}] "color Le" [0 0 0]
  "float density" [
"""
        )
        flat = d.reshape(-1)
        for i in range(0, flat.size, 4096):
            o.write(" ".join("%.9g" % x for x in flat[i : i + 4096]) + "\n")
        o.write("]\nWorldEnd\n")


def read_pfm(path):
    """pbrt-v2's PFM (bottom row first), as rows top-down."""
    with open(path, "rb") as f:
        assert f.readline().strip() == b"PF"
        w, h = map(int, f.readline().split())
        scale = float(f.readline())
        a = np.frombuffer(f.read(), dtype="<f4" if scale < 0 else ">f4").reshape(h, w, 3)
    return a[::-1].astype(np.float64)


def prod(a):
    """The production asset (`tools/bench/make_production_vdb.py`: 1.2 M
    active voxels of 0.476 units, a distant and a point light) at its
    defaults, against pbrt-v2 on the same grid (dense, as its volumegrid)
    at equal error; the reference is murk's, stratified, exact shadows at
    a quarter of the march step and half the shadow step, 32 spp. The
    background is set to 0 in every render (pbrt-v2 has none)."""
    d = a.prod_dir
    os.makedirs(d, exist_ok=True)
    scene = os.path.join(d, "prod_smoke.toml")
    if not os.path.exists(scene):
        subprocess.run(["/usr/bin/python3", os.path.join(ROOT, "tools", "bench", "make_production_vdb.py"), d], check=True)
    vdb_root(scene)
    base = os.path.join(d, "base.toml")
    variant_scene(scene, base, {"background": {"radiance": "[0.0, 0.0, 0.0]"}})
    voxel = 0.476
    ref_path = os.path.join(d, f"ref_{a.prod_ref_spp}.exr")
    if not os.path.exists(ref_path):
        sc = os.path.join(d, "ref.toml")
        variant_scene(
            base,
            sc,
            {
                "film": {"sampler": '"stratified"'},
                "integrator": {"shadow_cache": "false", "step": repr(voxel / 4), "shadow_step": repr(voxel)},
            },
        )
        w, c = render(sc, ref_path, a.prod_ref_spp, 2, 99)
        print(f"reference: {a.prod_ref_spp} spp in {w:.1f} s ({c:.1f} CPU s)")
    ref = rgb(ref_path)
    baseline = None
    target = a.prod_target
    stored = os.path.join(d, "pbrt_times.json")
    pb, pfm = os.path.join(d, "prod_smoke.pbrt"), os.path.join(d, "pbrt.pfm")
    if a.reuse_pbrt:
        # pbrt-v2's image from an earlier --pbrt run (its error does not
        # change), its times from that run or from --pbrt-times.
        if not os.path.exists(pfm):
            sys.exit(f"{pfm} missing: run once with --pbrt PBRT")
        if a.pbrt_times:
            wall, cpu = (float(x) for x in a.pbrt_times.split(","))
        elif os.path.exists(stored):
            with open(stored) as f:
                t = json.load(f)
            wall, cpu = t["wall"], t["cpu"]
        else:
            sys.exit(f"{stored} missing: give --pbrt-times WALL,CPU")
        img = read_pfm(pfm)[:, ::-1]
        target = rel_rmse(img, ref)
        print(f"pbrt-v2 16 spp (stored {pfm}): mean / reference {img.mean() / ref.mean():.4f}")
        baseline = f"| pbrt-v2 `lowdiscrepancy`, step {voxel / 2:.3f}, stored run (2 cores only) | 16 | {100 * target:.3f} % | | {wall:.2f} s ({cpu:.2f} s) |"
    elif a.pbrt:
        raw = os.path.join(d, "dense.raw")
        if not os.path.exists(raw):
            subprocess.run([MURK, "convert", os.path.join(d, "prod_smoke.vdb"), raw], check=True,
                           stdout=subprocess.DEVNULL)
        pbrt_v2_prod_scene(scene, raw, pb, pfm)
        wall, cpu = time_pbrt(a.pbrt, pb, 2, a.runs, d)
        with open(stored, "w") as f:
            json.dump({"wall": wall, "cpu": cpu}, f)
        img = read_pfm(pfm)[:, ::-1]
        target = rel_rmse(img, ref)
        print(f"pbrt-v2 16 spp: mean / reference {img.mean() / ref.mean():.4f}")
        baseline = f"| pbrt-v2 `lowdiscrepancy`, step {voxel / 2:.3f}, timed here (2 cores only) | 16 | {100 * target:.3f} % | | {wall:.2f} s ({cpu:.2f} s) |"
    table(
        "the production asset against a fine exact-shadow murk reference",
        base,
        ref,
        target,
        a.runs,
        variants=[("defaults", None, None)],
        baseline=baseline,
    )


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("what", choices=["smoke", "atmosphere", "cloud", "bias", "prod", "all"])
    p.add_argument("--runs", type=int, default=3, help="timed runs per cell (median)")
    p.add_argument("--ref-spp", type=int, default=256, help="atmosphere reference spp")
    p.add_argument("--vdb", default="/tmp/cloud300.vdb")
    p.add_argument("--size", type=int, default=512, help="cloud image size")
    p.add_argument("--exact", action="store_true", help="cloud: also time exact shadow rays (slow)")
    p.add_argument("--bias-size", type=int, default=128, help="cloud image size for the bias")
    p.add_argument("--pbrt", help="smoke, prod: also time this pbrt-v2 binary (built by you) on the same scene")
    p.add_argument("--prod-dir", default="/tmp/murk-bench-prod", help="prod: where the asset is written")
    p.add_argument("--prod-ref-spp", type=int, default=32, help="prod: reference spp")
    p.add_argument("--prod-target", type=float, default=0.03, help="prod: target error without --pbrt")
    p.add_argument("--reuse-pbrt", action="store_true",
                   help="prod: pbrt-v2's image and times from an earlier --pbrt run in --prod-dir")
    p.add_argument("--pbrt-times", help="prod, with --reuse-pbrt: pbrt-v2's WALL,CPU seconds (else the stored run's)")
    a = p.parse_args()
    if not os.path.exists(MURK):
        sys.exit(f"{MURK} missing: cargo build --release")
    for w in ("smoke", "atmosphere", "cloud", "bias") if a.what == "all" else (a.what,):
        FLAGS[:] = ["--handedness", "left"] if w in ("smoke", "bias") else []
        globals()[w](a)


if __name__ == "__main__":
    main()
