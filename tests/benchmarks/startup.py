#!/usr/bin/env python3
"""Whole-process wall time of the small commands, fresh processes, builds interleaved.

    python3 tests/benchmarks/startup.py NAME=PATH/barymap [NAME=PATH ...] [--rounds 7]
        [--graphs DIR]

Per build and command: the median and the range of --rounds runs of `barymap --version`,
`barymap optimize parking-garage.g2o` and `barymap optimize sphere2500.g2o` (from --graphs, default
../shared/data/posegraph; skipped with a message when absent), and the solve's own seconds from the
report, so that what the process pays before and after the solve shows. The CPU is named first.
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


def timed(cmd):
    start = time.perf_counter()
    done = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        sys.exit(f"startup: {' '.join(cmd)} failed ({done.returncode}): {done.stderr.strip()}")
    return wall


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("builds", nargs="+", help="NAME=PATH to a barymap executable")
    parser.add_argument("--rounds", type=int, default=7)
    here = os.path.dirname(os.path.abspath(__file__))
    parser.add_argument("--graphs", default=os.path.join(here, "..", "..", "..", "shared", "data", "posegraph"))
    args = parser.parse_args()
    builds = [b.split("=", 1) for b in args.builds]
    for name, path in builds:
        if not os.access(path, os.X_OK):
            sys.exit(f"startup: {name}: {path} is not an executable")
    work = tempfile.mkdtemp(prefix="barymap_startup_")
    commands = [("--version", lambda exe: [exe, "--version"], None)]
    for graph in ("parking-garage.g2o", "sphere2500.g2o"):
        src = os.path.join(args.graphs, graph)
        if not os.path.exists(src):
            print(f"({graph} not found in {args.graphs}: skipped)")
            continue
        report = os.path.join(work, graph + ".json")
        commands.append((f"optimize {graph}", lambda exe, s=src, r=report: [
            exe, "optimize", s, "-o", os.path.join(work, "out.g2o"), "--report", r, "--quiet"], report))
    print(f"CPU: {cpu_name()}; {args.rounds} fresh processes each, builds interleaved")
    print(f"{'command':28s} {'build':10s} {'median s':>9s} {'min-max s':>15s} {'solve s':>8s}")
    for label, make, report in commands:
        walls = {name: [] for name, _ in builds}
        solve = {}
        for _ in range(args.rounds):
            for name, path in builds:
                walls[name].append(timed(make(path)))
                if report:
                    with open(report) as f:
                        r = json.load(f)
                    solve[name] = r.get("solve_seconds", float("nan"))
        for name, _ in builds:
            w = walls[name]
            s = f"{solve[name]:.4f}" if name in solve else "-"
            print(f"{label:28s} {name:10s} {statistics.median(w):9.4f} {min(w):7.4f}-{max(w):7.4f} {s:>8s}")


if __name__ == "__main__":
    main()
