#!/usr/bin/env python3
"""pbrt-v2 against murk on the production asset, interleaved (README, "Benchmarks").

  $MURK_PY tools/bench/prod_interleaved.py PBRT MURK [MURK_B] [--rounds 5] [--spp 2] [--prod-dir DIR]

Needs the asset, `base.toml` and `prod_smoke.pbrt` that
`bench_equal_error.py prod --pbrt PBRT` writes to `--prod-dir` (and the
error it reports at that spp). Each round times one pbrt-v2 render on two
cores, then three murk renders on two threads and three on one (and the
same for MURK_B, a second build, when given), and prints the round's CPU
seconds (user + sys of the process) and pbrt-v2's CPU over each murk's
median. On a shared VM the host's speed drifts by tens of percent within
minutes, so `bench_equal_error.py`'s pbrt-then-murk timing mostly measures
the drift; the median of the rounds' ratios is the figure. Prints, asserts
nothing.
"""
import argparse
import resource
import statistics
import subprocess
import time


def run(cmd, cwd):
    """(wall, CPU) seconds of one process."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.perf_counter() - t0, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("pbrt")
    p.add_argument("murk", nargs="+", help="one or two murk binaries")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--spp", type=int, default=2, help="murk's spp (its equal-error spp)")
    p.add_argument("--prod-dir", default="/tmp/murk-bench-prod")
    a = p.parse_args()
    d = a.prod_dir
    ratios = {}
    for r in range(a.rounds):
        _, pcpu = run([a.pbrt, "--quiet", "--ncores", "2", "prod_smoke.pbrt"], d)
        cells = [f"round {r}: pbrt-v2 {pcpu:.2f} CPU s"]
        for b in a.murk:
            for th in (2, 1):
                cmd = [b, "render", "base.toml", "--spp", str(a.spp), "--threads", str(th),
                       "-o", "/tmp/prod_interleaved.exr", "--quiet"]
                cpu = statistics.median(run(cmd, d)[1] for _ in range(3))
                ratios.setdefault((b, th), []).append(pcpu / cpu)
                cells.append(f"{b} {th}t {cpu:.2f} CPU s ({pcpu / cpu:.1f}x)")
        print(" | ".join(cells), flush=True)
    for (b, th), v in ratios.items():
        print(f"{b}, {th} thread(s): median {statistics.median(v):.1f}x, rounds {min(v):.1f}-{max(v):.1f}x")


if __name__ == "__main__":
    main()
