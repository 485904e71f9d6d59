#!/usr/bin/env python3
"""barymap-dask: a chunked `barymap map` whose chunks run on a Dask cluster.

The sequence is cut as `barymap map --set scale.chunk_scans=N` cuts it (`barymap map-chunk
--plan`); each chunk is one `barymap map-chunk` task on a worker, writing its fragment under
--fragments (a path every worker and this process see); `barymap merge` then runs here. The
result is the chunked `barymap map` run's. A chunk whose task fails is retried (--retries) and one
whose worker is lost is run again by the scheduler; a fragment appears only once complete, and
each chunk's fragment is merged exactly once. The merge runs here and hands its loop
candidates' verification and its map tiles out as tasks too (`barymap merge --verify-dir`,
`barymap verify`, `barymap assemble`), one per worker and round or tiles, with the same decisions
and the same map as a merge that does them itself.

    barymap-dask SCANS -o OUT --chunk-scans 200                       # a local cluster
    barymap-dask SCANS -o OUT --chunk-scans 200 --scheduler tcp://HOST:8786
"""
import argparse
import ctypes
import glob
import os
import shutil
import signal
import socket
import subprocess
import sys
import time


def _die_with(parent):
    """A preexec_fn: PR_SET_PDEATHSIG, so that map-chunk, verify or assemble is killed with the worker that
    started it and a lost worker leaves no writer behind (the retry takes the fragment's lock, a
    round's part is not written twice). A worker killed before the call is caught by its pid."""
    def arm():
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)
        if os.getppid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)
    return arm


def _mark_worker(path):
    """Writes which worker process runs a task into `path`, whole (renamed into place): for
    operators, and the tests, which kill one mid-task."""
    with open(path + ".tmp", "w") as f:
        f.write(f"{socket.gethostname()} {os.getpid()}\n")
    os.replace(path + ".tmp", path)


def run_chunk(barymap, scans, scan_range, fragment, options):
    """One chunk on a worker: `barymap map-chunk`; returns where it ran."""
    _mark_worker(fragment + ".worker")
    cmd = [barymap, "map-chunk", scans, "--range", scan_range, "-o", fragment, "--quiet", *options]
    proc = subprocess.run(cmd, capture_output=True, text=True, preexec_fn=_die_with(os.getpid()))
    if proc.returncode != 0:
        raise RuntimeError(f"barymap map-chunk --range {scan_range} exited {proc.returncode}: {proc.stderr.strip()}")
    return f"{socket.gethostname()}:{os.getpid()}"


def run_part(barymap, command, jobs_file, part):
    """One part of the merge's work handed out on a worker: `barymap verify` of a round of its
    loop verification, or `barymap assemble` of its map tiles."""
    _mark_worker(f"{jobs_file[:-len('.jobs')]}.part-{part}.worker")
    proc = subprocess.run([barymap, command, jobs_file, "--part", str(part)], capture_output=True, text=True,
                          preexec_fn=_die_with(os.getpid()))
    if proc.returncode != 0 and not os.path.exists(jobs_file):
        # The merge took every part's results and removed the jobs: this is the rerun of a part
        # whose worker was lost after writing them.
        return f"{socket.gethostname()}:{os.getpid()} (already merged)"
    if proc.returncode != 0:
        raise RuntimeError(f"barymap {command} {jobs_file} --part {part} exited {proc.returncode}: "
                           f"{proc.stderr.strip()}")
    return f"{socket.gethostname()}:{os.getpid()}"


def merge_verifying(client, barymap, merge, verify_dir, parts, retries):
    """`merge` (a command) run here, each round of its loop verification and its map tiles handed
    out as `parts` tasks each; returns its exit code. A task that fails after its retries stops
    the merge."""
    shutil.rmtree(verify_dir, ignore_errors=True)  # rounds left by an earlier run are not this one's
    os.makedirs(verify_dir)
    proc = subprocess.Popen([*merge, "--verify-dir", verify_dir, "--verify-parts", str(parts)])
    submitted, futures = set(), []
    try:
        while proc.poll() is None:
            jobs = sorted(glob.glob(os.path.join(verify_dir, "round-*.jobs"))) + \
                glob.glob(os.path.join(verify_dir, "tiles.jobs"))
            for jobs_file in jobs:
                if jobs_file in submitted:
                    continue
                submitted.add(jobs_file)
                name = os.path.basename(jobs_file)[: -len(".jobs")]
                command = "assemble" if name == "tiles" else "verify"
                futures += [client.submit(run_part, barymap, command, jobs_file, i, key=f"barymap-{command}-{name}-{i}",
                                          pure=False, retries=retries) for i in range(parts)]
            for f in futures:
                if f.status == "error":
                    print(f"barymap-dask: a task of the merge failed: {f.exception()}", file=sys.stderr)
                    proc.kill()
                    proc.wait()
                    return 1
            futures = [f for f in futures if f.status != "finished"]
            time.sleep(0.05)
        rounds = sum(1 for j in submitted if not j.endswith("tiles.jobs"))
        print(f"barymap-dask: the merge verified {rounds} rounds of loop candidates"
              f"{' and assembled its map tiles' if len(submitted) > rounds else ''} on the cluster", file=sys.stderr)
        return proc.returncode
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def plan(barymap, scans, options):
    proc = subprocess.run([barymap, "map-chunk", scans, "--plan", *options], capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"barymap-dask: {proc.stderr.strip()}")
    return proc.stdout.split()


def main(argv=None):
    p = argparse.ArgumentParser(prog="barymap-dask", description=__doc__.split("\n\n")[0])
    p.add_argument("scans", help="the scan folder (the same path on every worker)")
    p.add_argument("-o", "--output", required=True, help="output folder of the merged map")
    p.add_argument("--chunk-scans", type=int, required=True, help="scans per chunk (scale.chunk_scans)")
    p.add_argument("--fragments", help="folder of the fragments, seen by every worker (default OUTPUT/fragments)")
    p.add_argument("--scheduler", help="tcp://HOST:PORT of a running Dask scheduler (default: a local cluster)")
    p.add_argument("--scheduler-file", help="a Dask scheduler file instead of --scheduler")
    p.add_argument("--workers", type=int, default=0, help="local cluster: worker processes (default: the cores)")
    p.add_argument("--barymap", default=shutil.which("barymap") or "barymap", help="the barymap executable")
    p.add_argument("--config", help="YAML configuration, as for barymap map")
    p.add_argument("--preset", help="as for barymap map")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="as for barymap map (repeatable)")
    p.add_argument("--gnss", help="GNSS fixes for the merge")
    p.add_argument("--retries", type=int, default=2, help="times a failed chunk is run again (default 2)")
    p.add_argument("--allow-degraded", action="store_true", help="passed to barymap merge")
    a = p.parse_args(argv)

    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        sys.exit("barymap-dask: Dask's distributed is not installed (apt-get install python3-distributed, "
                 "or pip install distributed)")

    scans = os.path.abspath(a.scans)
    barymap = os.path.abspath(a.barymap) if os.path.sep in a.barymap else a.barymap
    options = []
    if a.config:
        options += ["--config", os.path.abspath(a.config)]
    if a.preset:
        options += ["--preset", a.preset]
    for s in a.set:
        options += ["--set", s]
    options += ["--set", f"scale.chunk_scans={a.chunk_scans}"]
    ranges = plan(barymap, scans, options)
    fragments = os.path.abspath(a.fragments or os.path.join(a.output, "fragments"))
    os.makedirs(fragments, exist_ok=True)
    folder = {r: os.path.join(fragments, "scans_" + r.replace(":", "_")) for r in ranges}

    cluster = None
    if a.scheduler:
        client = Client(a.scheduler)
    elif a.scheduler_file:
        client = Client(scheduler_file=a.scheduler_file)
    else:
        cluster = LocalCluster(n_workers=a.workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    print(f"barymap-dask: {len(ranges)} chunks of {scans} on {client.scheduler.address}", file=sys.stderr)
    started = time.monotonic()
    try:
        # One task per chunk, keyed by its range: resubmitting a range is the same task, never a second.
        futures = {client.submit(run_chunk, barymap, scans, r, folder[r], options, key=f"barymap-chunk-{r}",
                                 pure=False, retries=a.retries): r for r in ranges}
        failed = []
        done = 0
        for future in as_completed(futures):
            r = futures[future]
            try:
                where = future.result()
                done += 1
                print(f"barymap-dask: chunk {r} done on {where} ({done}/{len(ranges)}, "
                      f"{time.monotonic() - started:.1f} s)", file=sys.stderr)
            except Exception as e:  # the task's own error, after its retries
                failed.append(r)
                print(f"barymap-dask: chunk {r} failed: {e}", file=sys.stderr)
        if failed:
            sys.exit(f"barymap-dask: {len(failed)} chunks failed ({', '.join(failed)}); nothing merged")
        merge = [barymap, "merge", *[folder[r] for r in ranges], "-o", a.output]
        if a.gnss:
            merge += ["--gnss", a.gnss]
        if a.allow_degraded:
            merge += ["--allow-degraded"]
        parts = max(1, len(client.scheduler_info().get("workers", {})))
        return merge_verifying(client, barymap, merge, os.path.join(fragments, "verify"), parts, a.retries)
    finally:
        client.close()
        if cluster:
            cluster.close()


if __name__ == "__main__":
    sys.exit(main())
