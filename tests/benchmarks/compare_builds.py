#!/usr/bin/env python3
"""Two or more builds of `barymap map` on the same scans, interleaved fresh processes.

    python3 tests/benchmarks/compare_builds.py SCANS_DIR REFERENCE_POSES NAME=BARYMAP [NAME=BARYMAP ...]
        [--rounds 2] [--set KEY=VALUE ...]

Each round runs every build once, in the order given, so that a slow spell of the machine falls
on all of them. Prints per build and round: wall seconds, CPU seconds (user + system), peak
memory, scans/s, ATE against the reference (`barymap eval` of the last build, SE(3)-aligned) and
loops accepted; then each build's scans/s against the first's, per round. An old build is made
with `git worktree add /tmp/old REV && cmake -S /tmp/old -B /tmp/old/build -G Ninja
-DBARYMAP_BUILD_TESTS=OFF -DBARYMAP_BUILD_BENCHMARKS=OFF && cmake --build /tmp/old/build -j2
--target barymap`.
"""
import argparse
import json
import os
import shutil
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from chunked_mapping import ate, cpu_name, run_map  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scans")
    p.add_argument("reference")
    p.add_argument("builds", nargs="+", help="NAME=PATH of a barymap executable")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--set", action="append", default=[], help="--set KEY=VALUE for every run")
    a = p.parse_args()
    builds = []
    for b in a.builds:
        name, sep, path = b.partition("=")
        if not sep or not os.access(path, os.X_OK):
            sys.exit(f"expected NAME=PATH of an executable barymap, got '{b}'")
        builds.append((name, path))
    print(f"CPU: {cpu_name()}")
    print(f"{'build':<12} {'round':>5} {'wall s':>8} {'CPU s':>8} {'peak GB':>8} {'scans/s':>8} {'ATE m':>9} {'loops':>5}")
    rates = {name: [] for name, _ in builds}
    work = tempfile.mkdtemp(prefix="barymap_compare_builds_")
    try:
        for r in range(a.rounds):
            for name, path in builds:
                out = os.path.join(work, "out")
                shutil.rmtree(out, ignore_errors=True)
                wall, cpu, peak = run_map(path, a.scans, out, a.set, allow_degraded=False)
                with open(os.path.join(out, "report.json")) as f:
                    report = json.load(f)
                rate = report["scans"] / wall
                rates[name].append(rate)
                print(f"{name:<12} {r + 1:>5} {wall:8.2f} {cpu:8.2f} {peak:8.2f} {rate:8.2f} "
                      f"{ate(builds[-1][1], out, a.reference):9.4f} {report['loops']['accepted']:>5}", flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    first = builds[0][0]
    for name, _ in builds[1:]:
        ratios = ", ".join(f"{x / b:.2f}x" for x, b in zip(rates[name], rates[first]))
        print(f"{name}: scans/s / {first} = {ratios}")


if __name__ == "__main__":
    main()
