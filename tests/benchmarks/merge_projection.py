#!/usr/bin/env python3
"""What a cluster of N nodes would take to map a sequence: chunks on the nodes, then the merge.

    python3 tests/benchmarks/merge_projection.py SCANS REFERENCE_POSES --chunk-scans 150
        [--nodes 1,2,4,8,16] [--barymap build/app/barymap] [--set KEY=VALUE ...] [--keep DIR]

Runs, one process at a time with one worker each (as one node would run it):
  1. the sequential `barymap map --set scale.workers=1`;
  2. each chunk of `map-chunk --plan` as `map-chunk --range` (wall time of each);
  3. `merge` of the fragments, whose report gives the loop verifications' seconds and rounds
     (the attempts of a round are verified together from one estimate: independent tasks;
     round -1 holds the attempts the chunks made, already in their wall).
Projected cluster wall for N nodes = the chunks spread over N nodes (longest first onto the
least loaded) + the merge's serial part (its wall minus its verifications and its map tiles) +
each round's verifications spread over the N nodes the same way + the map's tiles spread the
same way (report.json's map_tile_seconds; barymap-dask hands both out, `barymap verify` and
`barymap assemble`), with, for N > 1, one task start (a `barymap verify` process that exits at
once, timed here) for each round and for the tiles. Reading the fragments, the footprint pass
of the map, the solves and writing the files count as serial. Prints the CPU, the sequential and
merged ATE against the reference (`barymap eval`, SE(3)-aligned) and a table for each N with its
ratio to the sequential run.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from chunked_mapping import ate, cpu_name  # noqa: E402


def timed(args, codes=(0, 3)):
    start = time.monotonic()
    proc = subprocess.run(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.monotonic() - start
    if proc.returncode not in codes:
        sys.exit(f"failed ({' '.join(args)}):\n{proc.stderr}")
    return wall


def makespan(durations, nodes):
    """Longest first onto the least loaded node: the wall of independent tasks on `nodes`."""
    loads = [0.0] * nodes
    for d in sorted(durations, reverse=True):
        i = loads.index(min(loads))
        loads[i] += d
    return max(loads) if durations else 0.0


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scans")
    p.add_argument("reference")
    p.add_argument("--chunk-scans", type=int, required=True)
    p.add_argument("--nodes", default="1,2,4,8,16")
    p.add_argument("--barymap", default="build/app/barymap")
    p.add_argument("--set", action="append", default=[], dest="sets")
    p.add_argument("--keep", help="keep the outputs in this folder")
    a = p.parse_args()
    nodes = [int(x) for x in a.nodes.split(",")]
    work = a.keep or tempfile.mkdtemp(prefix="merge_projection_")
    os.makedirs(work, exist_ok=True)
    opts = []
    for s in a.sets + ["scale.workers=1", f"scale.chunk_scans={a.chunk_scans}"]:
        opts += ["--set", s]
    seq_opts = []
    for s in a.sets + ["scale.workers=1"]:
        seq_opts += ["--set", s]
    try:
        print(f"CPU: {cpu_name()}")
        seq_dir = os.path.join(work, "sequential")
        seq_wall = timed([a.barymap, "map", a.scans, "-o", seq_dir, "--quiet", "--allow-degraded", *seq_opts])
        ranges = subprocess.run([a.barymap, "map-chunk", a.scans, "--plan", *opts], capture_output=True, text=True,
                                check=True).stdout.split()
        chunk_walls, frags = [], []
        for r in ranges:
            f = os.path.join(work, "fragment_" + r.replace(":", "_"))
            chunk_walls.append(timed([a.barymap, "map-chunk", a.scans, "--range", r, "-o", f, "--quiet", *opts]))
            frags.append(f)
        merged_dir = os.path.join(work, "merged")
        merge_wall = timed([a.barymap, "merge", *frags, "-o", merged_dir, "--quiet", "--allow-degraded"])
        with open(os.path.join(merged_dir, "report.json")) as f:
            report = json.load(f)
        rounds = {}
        merged_attempts = [at for at in report["loops"]["attempts"] if at["round"] >= 0]  # -1: in a chunk
        for at in merged_attempts:
            rounds.setdefault(at["round"], []).append(at["seconds"])
        verify_total = sum(sum(v) for v in rounds.values())
        tiles = report.get("map_tile_seconds", [])
        tiles_total = sum(tiles)
        serial = merge_wall - verify_total - tiles_total
        start = min(timed([a.barymap, "verify", os.path.join(work, "none.jobs"), "--part", "0"], codes=(1,))
                    for _ in range(3))
        stages = report["stage_seconds"]
        own = {k: round(v, 2) for k, v in stages.items() if not k.startswith("fragments: ") and v > 0}
        seq_ate = ate(a.barymap, seq_dir, a.reference)
        merged_ate = ate(a.barymap, merged_dir, a.reference)
        print(f"sequential (1 worker): {seq_wall:.2f} s, ATE {seq_ate:.4f} m")
        print(f"chunks: {len(ranges)} of {a.chunk_scans} scans, " +
              ", ".join(f"{w:.2f}" for w in chunk_walls) + " s")
        print(f"merge: {merge_wall:.2f} s wall (1 worker), of which loop verifications {verify_total:.2f} s in "
              f"{len(rounds)} rounds, {len(merged_attempts)} attempts (and "
              f"{len(report['loops']['attempts']) - len(merged_attempts)} in the chunks), map tiles "
              f"{tiles_total:.2f} s in {len(tiles)}; serial {serial:.2f} s; task start {start:.2f} s; "
              f"ATE {merged_ate:.4f} m, status {report['status']}")
        print(f"merge stages: {own}")
        print()
        print("| nodes | chunks | merge serial | verifications | map tiles | projected wall | / sequential |")
        print("|---|---|---|---|---|---|---|")
        for n in nodes:
            starts = start if n > 1 else 0.0
            chunks = makespan(chunk_walls, n)
            verify = sum(makespan(v, n) + starts for v in rounds.values())
            assembly = makespan(tiles, n) + (starts if tiles else 0.0)
            total = chunks + serial + verify + assembly
            print(f"| {n} | {chunks:.2f} s | {serial:.2f} s | {verify:.2f} s | {assembly:.2f} s | {total:.2f} s | "
                  f"{total / seq_wall:.2f}x |")
    finally:
        if not a.keep:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
