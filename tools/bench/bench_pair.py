#!/usr/bin/env python3
"""Paired A/B timing of two murk binaries on one scene (README, "Benchmarks").

  python3 tools/bench/bench_pair.py A B SCENE [--runs 3] [--b-arg ARG]... [-- RENDER ARGS...]

Each run starts `A render SCENE --threads 1` and `B render SCENE --threads 1`
at the same moment, each pinned to its own core (swapped every run), so the
host's drifts (up to ~35 % on a shared VM within minutes) hit both alike; a
sequential A-then-B comparison mostly measures the drift. Prints each
pair's CPU seconds (user + sys of the process) and the median B/A ratio.
Run A against A first: the spread of that ratio is the method's noise
floor on your host. `--b-arg` (repeatable) gives B an argument A does not
get: one binary against itself with and without a flag, e.g. still
against blurred with `--b-arg=--shutter=-0.25,0.25`. Needs two cores;
prints, asserts nothing.
"""
import argparse
import os
import statistics
import subprocess
import sys
import tempfile


def start(binary, scene, out, extra, cpu):
    """Start a 1-thread render pinned to core `cpu`."""
    cmd = [binary, "render", scene, "-o", out, "--threads", "1", *extra]
    return subprocess.Popen(
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        preexec_fn=lambda: os.sched_setaffinity(0, {cpu}),
    )


def cpu_of(proc):
    """Wait for `proc`; its user + sys CPU seconds (os.wait4's rusage)."""
    _, status, ru = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        err = proc.stderr.read().decode(errors="replace").strip().splitlines()
        sys.exit(f"{proc.args[0]} failed ({proc.returncode}): {err[-1] if err else ''}")
    return ru.ru_utime + ru.ru_stime


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("scene")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--b-arg", action="append", default=[], help="an argument for B only")
    # Everything after `--` goes to both renders.
    argv = sys.argv[1:]
    cut = argv.index("--") if "--" in argv else len(argv)
    a = ap.parse_args(argv[:cut])
    extra = argv[cut + 1 :]
    cores = sorted(os.sched_getaffinity(0))[:2]
    if len(cores) < 2:
        sys.exit("bench_pair needs two cores (one per binary)")
    for b in (a.a, a.b):
        if not (os.path.isfile(b) and os.access(b, os.X_OK)):
            sys.exit(f"{b}: not an executable file")
    if not os.path.isfile(a.scene):
        sys.exit(f"{a.scene}: no such scene file")
    ratios = []
    with tempfile.TemporaryDirectory() as tmp:
        for run in range(a.runs):
            # The cores swap every run: one may be slower than the other.
            ca_core, cb_core = cores[run % 2], cores[1 - run % 2]
            pa = start(a.a, a.scene, os.path.join(tmp, "a.exr"), extra, ca_core)
            pb = start(a.b, a.scene, os.path.join(tmp, "b.exr"), extra + a.b_arg, cb_core)
            ca, cb = cpu_of(pa), cpu_of(pb)
            ratios.append(cb / ca)
            print(f"run {run + 1}: A {ca:.2f} s  B {cb:.2f} s  B/A {cb / ca:.3f}")
    print(f"median B/A {statistics.median(ratios):.3f} over {len(ratios)} runs")


if __name__ == "__main__":
    main()
