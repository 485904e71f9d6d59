#!/usr/bin/env python3
"""Benchmark: `barymap optimize` side by side with GTSAM's Levenberg-Marquardt on one graph.

GTSAM is not a barymap dependency: install it for the measurement only (`pip install gtsam`).
Rounds alternate: GTSAM LM to convergence from the file's vertices (5 timed runs in a fresh
Python process, the first pose held by a tight prior), then 5 runs of `barymap optimize` (its
report's solve_seconds, each a fresh process). Interleaving keeps both sides under the same machine
load; medians are compared. A process's first solve pays one-time costs on either side (first
touches of buffers, thread pools, lazy binding): GTSAM's first run in each process is its cold
time, its later runs its warm time, and barymap's fresh processes are compared with both.

  tests/benchmarks/gtsam_side_by_side.py GRAPH.g2o [--rounds 5] [--barymap build/app/barymap]
                                         [--in-process build/tests/benchmarks/backend_benchmark]
                                         [-- extra barymap optimize options, e.g. --refine 10]

--in-process adds a third side: 5 solves per round in one process (`backend_benchmark --repeat`),
as GTSAM's runs share one process; only `--refine N` is passed on to it.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from chunked_mapping import cpu_name  # noqa: E402


def gtsam_runs(path, runs):
    """The runs' times and objective, in a fresh Python process (its first run is cold)."""
    out = subprocess.run([sys.executable, os.path.abspath(__file__), "--gtsam-worker", path, str(runs)],
                         check=True, capture_output=True, text=True).stdout.split()
    return [float(t) for t in out[:-1]], float(out[-1])


def gtsam_worker(path, runs):
    import gtsam
    import numpy as np
    graph, initial = gtsam.readG2o(path, True)
    prior = gtsam.noiseModel.Diagonal.Variances(np.array([1e-6] * 3 + [1e-4] * 3))
    graph.add(gtsam.PriorFactorPose3(0, initial.atPose3(0), prior))
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        optimizer = gtsam.LevenbergMarquardtOptimizer(graph, initial, gtsam.LevenbergMarquardtParams())
        result = optimizer.optimize()
        times.append(time.perf_counter() - t0)
    print(*times, graph.error(result))


def barymap_runs(exe, path, extra, runs):
    times, objective, kernels = [], None, "?"
    with tempfile.TemporaryDirectory() as tmp:
        out, report = os.path.join(tmp, "out.g2o"), os.path.join(tmp, "report.json")
        for _ in range(runs):
            subprocess.run([exe, "optimize", path, "-o", out, "--report", report, "--quiet"] + extra,
                           check=True, stdout=subprocess.DEVNULL)
            with open(report) as f:
                r = json.load(f)
            times.append(r["solve_seconds"])
            objective = r["objective_after"]
            kernels = r.get("dense_kernels", "?")
    return times, objective, kernels


def in_process_runs(exe, path, extra, runs):
    cmd = [exe, "--repeat", path, str(runs)]
    if "--refine" in extra:
        cmd += ["--refine", extra[extra.index("--refine") + 1]]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return [float(line.split()[2]) for line in out.splitlines() if line.startswith("run ")]


def main():
    argv = sys.argv[1:]
    if argv[:1] == ["--gtsam-worker"]:
        return gtsam_worker(argv[1], int(argv[2]))
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    argv = argv[:argv.index("--")] if "--" in argv else argv
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("graph")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--barymap", default="build/app/barymap")
    parser.add_argument("--in-process", default=None, metavar="BACKEND_BENCHMARK")
    args = parser.parse_args(argv)
    try:
        import gtsam  # noqa: F401
    except ImportError:
        print("gtsam is not installed (pip install gtsam): nothing to compare against")
        return 2
    print(f"CPU: {cpu_name()}")
    g_cold, g_times, b_times, p_times = [], [], [], []
    for _ in range(args.rounds):
        t, g_obj = gtsam_runs(args.graph, 5)
        g_cold.append(t[0])
        g_times += t[1:]
        t, b_obj, kernels = barymap_runs(args.barymap, args.graph, extra, 5)
        b_times += t
        if args.in_process:
            p_times += in_process_runs(args.in_process, args.graph, extra, 5)[1:]
    g, gc, b = statistics.median(g_times), statistics.median(g_cold), statistics.median(b_times)

    def spread(times):
        return f"(min {min(times):.4f}, max {max(times):.4f}, {len(times)} runs)"

    print(f"GTSAM LM   warm median {g:.4f} s {spread(g_times)}, cold (first in its process) {gc:.4f} s "
          f"{spread(g_cold)}  0.5 chi2 {g_obj:.7g}")
    print(f"barymap    fresh processes median {b:.4f} s {spread(b_times)}  0.5 chi2 {b_obj:.7g}  "
          f"options: {' '.join(extra) or '(default)'}  kernels: {kernels}")
    print(f"speed-up, barymap fresh against GTSAM warm {g / b:.1f}x, against GTSAM cold {gc / b:.1f}x")
    if p_times:
        p = statistics.median(p_times)
        print(f"barymap in one process, after its first solve: median {p:.4f} s {spread(p_times)}, "
              f"against GTSAM warm {g / p:.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
