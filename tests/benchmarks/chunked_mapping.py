#!/usr/bin/env python3
"""One-pass against chunked `barymap map` on the same scans, interleaved fresh processes.

    python3 tests/benchmarks/chunked_mapping.py SCANS_DIR REFERENCE_POSES [--chunks 100,50]
        [--fragments 100] [--workers 2] [--rounds 2] [--barymap build/app/barymap] [--set KEY=VALUE ...]

--fragments runs the same chunks as separate `barymap map-chunk` processes (at most --workers at
once) and `barymap merge`, as barymap-dask does on one machine; its wall time includes them all.

Prints, per configuration and round: wall seconds, CPU seconds (user + system), peak memory,
ATE against the reference (`barymap eval`, SE(3)-aligned), loops accepted and the run's status;
then the wall-time ratio of each chunked configuration to the one pass (default workers, and one
worker), per round. The CPU is named first: an absolute time holds only for its machine.
"""
import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time


def cpu_name():
    model, flags = "unknown CPU", ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name") and model == "unknown CPU":
                    model = line.split(":", 1)[1].strip()
                if line.startswith("flags") and not flags:
                    flags = line
    except OSError:
        pass
    width = "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "SSE"
    return f"{model}, {width}, {os.cpu_count()} CPUs"


def run_map(barymap, scans, out, sets, allow_degraded=True):
    """allow_degraded=False: builds before --allow-degraded (issue 11); their exit 3 is a result too."""
    args = [barymap, "map", scans, "-o", out, "--quiet"] + (["--allow-degraded"] if allow_degraded else [])
    for s in sets:
        args += ["--set", s]
    start = time.monotonic()
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.monotonic() - start
    stderr = proc.stderr.read().decode()
    proc.stderr.close()
    if os.waitstatus_to_exitcode(status) not in ((0,) if allow_degraded else (0, 3)):
        sys.exit(f"barymap map failed ({' '.join(args)}):\n{stderr}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0 / 1024.0


def run_fragments(barymap, scans, out, chunk_scans, workers, sets):
    """map-chunk processes, `workers` at a time, then merge: wall, CPU (children), peak of any."""
    opts = []
    for x in sets + [f"scale.chunk_scans={chunk_scans}"]:
        opts += ["--set", x]
    ranges = subprocess.run([barymap, "map-chunk", scans, "--plan", *opts], capture_output=True, text=True,
                            check=True).stdout.split()
    frags = [os.path.join(out + "_frags", r.replace(":", "_")) for r in ranges]
    start = time.monotonic()
    cpu = peak = 0.0
    pending = list(zip(ranges, frags))
    running = {}
    while pending or running:
        while pending and len(running) < workers:
            r, f = pending.pop(0)
            proc = subprocess.Popen([barymap, "map-chunk", scans, "--range", r, "-o", f, "--quiet", *opts],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            running[proc.pid] = r
        pid, status, usage = os.wait4(-1, 0)
        if pid in running:
            if os.waitstatus_to_exitcode(status) != 0:
                sys.exit(f"barymap map-chunk --range {running[pid]} failed")
            del running[pid]
            cpu += usage.ru_utime + usage.ru_stime
            peak = max(peak, usage.ru_maxrss / 1024.0 / 1024.0)
    proc = subprocess.Popen([barymap, "merge", *frags, "-o", out, "--quiet", "--allow-degraded"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit("barymap merge failed")
    shutil.rmtree(out + "_frags", ignore_errors=True)
    return time.monotonic() - start, cpu + usage.ru_utime + usage.ru_stime, max(peak, usage.ru_maxrss / 1024.0 / 1024.0)


def ate(barymap, out, reference):
    text = subprocess.run([barymap, "eval", os.path.join(out, "poses_kitti.txt"), reference],
                          capture_output=True, text=True, check=True).stdout
    m = re.search(r"ATE rmse: ([0-9.eE+-]+) m", text)
    return float(m.group(1)) if m else float("nan")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scans")
    p.add_argument("reference")
    p.add_argument("--chunks", default="100", help="comma-separated scale.chunk_scans values [100]")
    p.add_argument("--fragments", default="", help="comma-separated chunk sizes run as map-chunk processes + merge")
    p.add_argument("--workers", type=int, default=0, help="scale.workers (0: the available cores)")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--barymap", default=os.path.join(os.path.dirname(__file__), "../../build/app/barymap"))
    p.add_argument("--set", action="append", default=[], help="more --set KEY=VALUE for every run")
    a = p.parse_args()
    # The one pass with one worker is issue 14's "sequential run" (one thread tracking and
    # registering; the default one pass shares registration with a second thread).
    configs = [("one pass", ["scale.chunk_scans=0"]), ("one pass, 1 worker", ["scale.chunk_scans=0", "scale.workers=1"])]
    for c in a.chunks.split(","):
        configs.append((f"chunks of {c}", [f"scale.chunk_scans={c}", f"scale.workers={a.workers}"]))
    for c in filter(None, a.fragments.split(",")):
        configs.append((f"fragments of {c}", int(c)))
    print(f"CPU: {cpu_name()}")
    print(f"{'configuration':<20} {'round':>5} {'wall s':>8} {'CPU s':>8} {'peak GB':>8} {'ATE m':>9} "
          f"{'loops':>5} {'chunks':>6} status")
    walls = {name: [] for name, _ in configs}
    work = tempfile.mkdtemp(prefix="barymap_chunk_bench_")
    try:
        for r in range(a.rounds):
            for name, sets in configs:
                out = os.path.join(work, "out")
                shutil.rmtree(out, ignore_errors=True)
                if isinstance(sets, int):
                    wall, cpu, peak = run_fragments(a.barymap, a.scans, out, sets, a.workers or os.cpu_count(), a.set)
                else:
                    wall, cpu, peak = run_map(a.barymap, a.scans, out, sets + a.set)
                with open(os.path.join(out, "report.json")) as f:
                    report = json.load(f)
                walls[name].append(wall)
                print(f"{name:<20} {r + 1:>5} {wall:8.2f} {cpu:8.2f} {peak:8.2f} {ate(a.barymap, out, a.reference):9.4f} "
                      f"{report['loops']['accepted']:>5} {report['chunks']:>6} {report['status']}", flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    for reference in ("one pass", "one pass, 1 worker"):
        for name, _ in configs[2:]:
            ratios = ", ".join(f"{w / b:.2f}" for w, b in zip(walls[name], walls[reference]))
            print(f"{name}: wall time / {reference} = {ratios}")


if __name__ == "__main__":
    main()
