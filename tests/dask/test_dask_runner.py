#!/usr/bin/env python3
"""Test: barymap-dask on a real Dask scheduler and four worker processes on loopback. One worker
is killed while it runs a chunk, the chunk is run again on another; a second is killed while it
verifies part of a round of the merge's loop candidates, the part is verified again; a third
while it assembles part of the map's tiles, assembled again on the last; and the merged map
equals the chunked `barymap map` run's (poses and map.pcd, byte for byte).

usage: test_dask_runner.py BARYMAP_EXE DRIVER   (exit 77: Dask is not installed, skipped)
"""
import glob
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time


def fail(msg):
    print("FAIL: " + msg, file=sys.stderr)
    sys.exit(1)


def wait_for(path_glob, seconds, what, poll=0.1):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        found = glob.glob(path_glob)
        if found:
            return found
        time.sleep(poll)
    fail(f"no {what} after {seconds} s")


def main():
    barymap, driver = sys.argv[1], sys.argv[2]
    try:
        import distributed  # noqa: F401
    except ImportError:
        print("SKIPPED: Dask's distributed is not installed (apt-get install python3-distributed)")
        return 77
    work = tempfile.mkdtemp(prefix="barymap_dask_")
    procs = []
    try:
        seq = os.path.join(work, "seq")
        subprocess.run([barymap, "simulate", seq, "--scans", "90", "--seed", "11", "--quiet"], check=True)
        scans = os.path.join(seq, "scans")
        # Small tiles: the map's assembly takes long enough on a worker to be killed mid-task.
        chunk = ["--set", "scale.chunk_scans=30", "--set", "map.tile_size=15"]
        subprocess.run([barymap, "map", scans, "-o", os.path.join(work, "local"), "--quiet", *chunk], check=True)

        sched_file = os.path.join(work, "scheduler.json")
        log = open(os.path.join(work, "cluster.log"), "w")
        py = sys.executable
        procs.append(subprocess.Popen([py, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port",
                                       "0", "--no-dashboard", "--scheduler-file", sched_file], stdout=log, stderr=log))
        wait_for(sched_file, 60, "scheduler file")
        workers = {}
        for name in ("a", "b", "c", "d"):
            p = subprocess.Popen([py, "-m", "distributed.cli.dask_worker", "--scheduler-file", sched_file,
                                  "--nthreads", "1", "--no-nanny", "--no-dashboard", "--name", name,
                                  "--host", "127.0.0.1"], stdout=log, stderr=log)
            procs.append(p)
            workers[p.pid] = p
        time.sleep(3)  # all connected before the chunks are handed out

        fragments = os.path.join(work, "fragments")
        out = os.path.join(work, "dask")
        run_log = os.path.join(work, "driver.log")
        with open(run_log, "w") as dl:
            driver_proc = subprocess.Popen([py, driver, scans, "-o", out, "--chunk-scans", "30", "--fragments",
                                            fragments, "--scheduler-file", sched_file, "--barymap", barymap,
                                            "--set", "map.tile_size=15"],
                                           stdout=dl, stderr=dl)
            procs.append(driver_proc)
            marker = wait_for(os.path.join(fragments, "*.worker"), 120, "chunk started on a worker")[0]
            time.sleep(0.5)  # the chunk's map-chunk is running (a 30-scan chunk takes about 2 s)
            host_pid = open(marker).read().split()
            victim = int(host_pid[1])
            if victim not in workers:
                fail(f"the chunk ran in process {victim}, not in one of the workers {list(workers)}")
            os.kill(victim, signal.SIGKILL)
            killed_chunk = os.path.basename(marker)[: -len(".worker")]
            print(f"killed worker {victim} while it ran {killed_chunk}")
            killed = {victim}

            def kill_part(pattern, result, doing):
                """Kills the worker of the first task of the merge matching `pattern` as it starts."""
                marker = wait_for(os.path.join(fragments, "verify", pattern), 300, f"{doing} started on a worker",
                                  poll=0.005)[0]
                pid = int(open(marker).read().split()[1])
                if pid not in workers or pid in killed:
                    fail(f"{doing} ran in process {pid}, not in a live worker")
                os.kill(pid, signal.SIGKILL)
                killed.add(pid)
                if os.path.exists(marker[: -len(".worker")] + result):
                    fail(f"{doing} wrote its {result} before the worker was killed: not killed mid-task")
                print(f"killed worker {pid} in {doing}, {os.path.basename(marker)[: -len('.worker')]}")

            kill_part("round-*.part-*.worker", ".verdicts", "a verification task")
            kill_part("tiles.part-*.worker", ".index", "a map tiles task")
            code = driver_proc.wait(timeout=600)
        text = open(run_log).read()
        print(text)
        if code != 0:
            fail(f"barymap-dask exited {code}")
        if "verified" not in text or "and assembled its map tiles on the cluster" not in text:
            fail("the merge did not hand its verification and its map tiles out")
        if text.count("done on") != 3:
            fail("expected three chunks done")
        done_lines = [line for line in text.splitlines() if "done on" in line]
        chunk_range = killed_chunk[len("scans_"):].replace("_", ":")
        if any(f"chunk {chunk_range} done on" in line and f":{victim} " in line for line in done_lines):
            fail(f"chunk {chunk_range} was reported done by the killed worker {victim}")
        # One complete fragment per chunk, no staging left behind, merged once: the chunked run's result.
        frags = sorted(d for d in glob.glob(os.path.join(fragments, "scans_*")) if os.path.isdir(d))
        if len(frags) != 3:
            fail(f"expected 3 fragments, found {frags}")
        for d in frags:
            if not os.path.isfile(os.path.join(d, "manifest.yaml")):
                fail(f"{d} has no manifest")
            if glob.glob(os.path.join(d, ".staging.*")):
                fail(f"{d} still holds a staging folder")
        for name in ("poses_kitti.txt", "map.pcd"):
            with open(os.path.join(work, "local", name), "rb") as f1, open(os.path.join(out, name), "rb") as f2:
                if f1.read() != f2.read():
                    fail(f"{name} of the Dask run differs from the local chunked run's")
        print("OK: the Dask run with workers killed mid-chunk, mid-verification and mid-assembly equals the local "
              "chunked run")
        return 0
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
