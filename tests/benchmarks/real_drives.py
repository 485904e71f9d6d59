#!/usr/bin/env python3
"""The front end on the shared real sequences, side by side with KISS-ICP when it is installed.

    python3 tests/benchmarks/real_drives.py [--barymap build/app/barymap] [--shared ../shared]
        [--only livox,ouster] [--thin 1,2,4] [--no-kiss] [--no-audit] [--raw SCANS] [--set KEY=VALUE ...]
        [--keep DIR]

Runs `barymap map` with its defaults on the Livox walk (data/lidar/fastlivo_hku1_avia) and the
Ouster car drive (data/lidar/mulran_riverside02_os1), each whole and thinned to every 2nd and 4th
scan, and prints one table: ATE (SE(3)-aligned), median and 90th-percentile step error, steps off
by more than 1 m, loops (true / false against the reference), status and exit code, scans/s. On
the Ouster drive the step errors and a second ATE are measured on the stretches where its
reference is trustworthy (its SOURCES.md), and the steps its own scans dispute there (scipy's
kd-tree, `pip install scipy`: point-to-point ICP of the scan pair from the reference's relative
pose lands more than 1 m away and matches better) are counted apart ("undisputed": steps off by
more than 1 m of the undisputed ones). The CPU is named first: a time holds only for its machine.
A sequence that is absent is skipped with a message.

KISS-ICP (`pip install kiss-icp`) runs its KissICP odometry with its default configuration on the
same scans (deskewing off: these keyframes have no per-point time), in this process (scans/s
counts its registration and the PCD reading). --raw N adds a simulated raw 64-beam 10 Hz drive
(`barymap simulate --route drive --beams 64`), both against its ground truth.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from chunked_mapping import cpu_name  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))

# (name, folder under data/lidar, stretches of scans whose reference steps are trustworthy
# (inclusive), stretches scored by ATE alone, the revisit to close: two scan ranges)
SEQUENCES = {
    "livox": ("fastlivo_hku1_avia", None, [], None),
    "ouster": ("mulran_riverside02_os1", [(37, 65), (92, 110), (122, 220)], [(122, 220)],
               ((74, 85), (97, 111))),
}
FALSE_LOOP_METRES = 2.0  # a loop between scans farther apart than this in the reference is false


def read_kitti(path):
    poses = []
    with open(path) as f:
        for line in f:
            v = [float(x) for x in line.split()]
            if len(v) == 12:
                T = np.eye(4)
                T[:3, :4] = np.array(v).reshape(3, 4)
                poses.append(T)
    return poses


def align_se3(est, ref):
    """Umeyama without scale: R, t minimising |R est + t - ref|."""
    mu_e, mu_r = est.mean(0), ref.mean(0)
    H = (est - mu_e).T @ (ref - mu_r)
    U, _, Vt = np.linalg.svd(H)
    S = np.eye(3)
    if np.linalg.det(Vt.T @ U.T) < 0:
        S[2, 2] = -1
    R = Vt.T @ S @ U.T
    return R, mu_r - R @ mu_e


def ate(est, ref, idx):
    e = np.array([est[i][:3, 3] for i in idx])
    r = np.array([ref[i][:3, 3] for i in idx])
    R, t = align_se3(e, r)
    return float(np.sqrt(np.mean(np.sum((e @ R.T + t - r) ** 2, axis=1))))


def step_errors(est, ref, pairs):
    out = []
    for a, b in pairs:
        d_ref = np.linalg.inv(ref[a]) @ ref[b]
        d_est = np.linalg.inv(est[a]) @ est[b]
        out.append(float(np.linalg.norm((np.linalg.inv(d_ref) @ d_est)[:3, 3])))
    return np.array(out)


def thinned(src_dir, step, work):
    """A folder of every step-th scan (links) with its times.txt; the original folder for 1."""
    scans = os.path.join(src_dir, "Scans")
    names = sorted(n for n in os.listdir(scans) if n.endswith(".pcd"))
    times = [line.strip() for line in open(os.path.join(src_dir, "times.txt")) if line.strip()][:len(names)]
    kept = list(range(0, len(names), step))
    if step == 1:
        return scans, kept
    seq = os.path.join(work, f"thin{step}")
    os.makedirs(os.path.join(seq, "Scans"))
    for k in kept:
        os.symlink(os.path.join(scans, names[k]), os.path.join(seq, "Scans", names[k]))
    with open(os.path.join(seq, "times.txt"), "w") as f:
        f.write("".join(times[k] + "\n" for k in kept))
    return os.path.join(seq, "Scans"), kept


def read_pcd_xyz(path):
    with open(path, "rb") as f:
        header = {}
        while True:
            line = f.readline().decode("ascii", "replace").strip()
            if line and not line.startswith("#"):
                key, _, value = line.partition(" ")
                header[key] = value.split()
            if line.startswith("DATA"):
                break
        fields, sizes, counts = header["FIELDS"], [int(s) for s in header["SIZE"]], header.get("COUNT")
        counts = [int(c) for c in counts] if counts else [1] * len(fields)
        n = int(header["POINTS"][0])
        if header["DATA"][0] != "binary" or any(s != 4 for s in sizes) or any(c != 1 for c in counts):
            raise ValueError(f"{path}: only binary float32 PCD is read here")
        data = np.frombuffer(f.read(n * 4 * len(fields)), dtype=np.float32).reshape(n, len(fields))
        xyz = data[:, [fields.index("x"), fields.index("y"), fields.index("z")]].astype(np.float64)
        return xyz[np.all(np.isfinite(xyz), axis=1)]


def audit_reference(src, ref, pairs):
    """Steps (a, b) of the reference that its own scans dispute: point-to-point ICP of scan b's
    points off the ground onto scan a's, started at the reference's relative pose, converges more
    than 1 m away and matches at least 0.1 more of the points (within 0.3 m) there; a step against
    the carrier's direction of travel (reversing) is also tried from its mirror, the way it
    drives. Independent of barymap: the data against its reference. None without scipy."""
    try:
        from scipy.spatial import cKDTree
    except ImportError:
        return None

    def cloud(i):
        p = read_pcd_xyz(os.path.join(src, "Scans", f"{i:06d}.pcd"))
        ground = np.percentile(p[:, 2], 10) + 0.4
        return p[p[:, 2] > ground]

    def icp(tree, source, T):
        for _ in range(40):
            p = source @ T[:3, :3].T + T[:3, 3]
            d, i = tree.query(p, distance_upper_bound=1.0)
            m = np.isfinite(d)
            if m.sum() < 10:
                break
            P, Q = p[m], tree.data[i[m]]
            mp, mq = P.mean(0), Q.mean(0)
            U, _, Vt = np.linalg.svd((P - mp).T @ (Q - mq))
            D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
            R = Vt.T @ D @ U.T
            step = np.eye(4)
            step[:3, :3], step[:3, 3] = R, mq - R @ mp
            T = step @ T
        return T

    # The carrier's direction of travel in its own frame: the sign of most steps along x.
    axis = np.sign(np.median([(np.linalg.inv(ref[a]) @ ref[b])[0, 3] for a, b in pairs]))
    disputed = set()
    for a, b in pairs:
        target, source = cloud(a), cloud(b)
        tree = cKDTree(target)
        start = np.linalg.inv(ref[a]) @ ref[b]

        def matched(X):
            return float(np.mean(tree.query(source @ X[:3, :3].T + X[:3, 3])[0] < 0.3))
        starts = [start]
        # A step against the direction of travel (a car reversing): also tried the way it drives.
        if axis != 0 and axis * start[0, 3] < -1.0:
            mirrored = start.copy()
            mirrored[0, 3] = -start[0, 3]
            starts.append(mirrored)
        for s0 in starts:
            T = icp(tree, source, s0.copy())
            if np.linalg.norm((np.linalg.inv(start) @ T)[:3, 3]) > 1.0 and matched(T) >= matched(start) + 0.1:
                disputed.add((a, b))
    return disputed


def score(est, ref, kept, spec, loops, disputed=None):
    """Metrics of poses `est` (one per kept scan, in the kept scans' order) against `ref`."""
    _, stretches, ate_stretches, revisit = spec
    pos = {k: i for i, k in enumerate(kept)}
    ref_k = [ref[k] for k in kept]
    row = {"ate": ate(est, ref_k, range(len(kept)))}
    pairs = [(i, i + 1) for i in range(len(kept) - 1)]
    if stretches:
        pairs = [(pos[a], pos[b]) for a, b in zip(kept, kept[1:])
                 if any(lo <= a and b <= hi for lo, hi in stretches)]
    errs = step_errors(est, ref_k, pairs)
    row.update(steps=len(errs), median=float(np.median(errs)) if len(errs) else float("nan"),
               p90=float(np.percentile(errs, 90)) if len(errs) else float("nan"), off=int(np.sum(errs > 1.0)))
    if disputed is not None:
        keep = [k for k, (i, j) in enumerate(pairs) if (kept[i], kept[j]) not in disputed]
        row["off_undisputed"] = f"{int(np.sum(errs[keep] > 1.0))}/{len(keep)}"
    for lo, hi in ate_stretches:
        idx = [pos[k] for k in kept if lo <= k <= hi]
        row[f"ate {lo}-{hi}"] = ate(est, ref_k, idx) if len(idx) >= 3 else float("nan")
    if loops is not None:
        true = false = revisit_loops = 0
        for a, b in loops:
            d = float(np.linalg.norm(ref[a][:3, 3] - ref[b][:3, 3]))
            true += d <= FALSE_LOOP_METRES
            false += d > FALSE_LOOP_METRES
            if revisit and any(r1[0] <= x <= r1[1] and r2[0] <= y <= r2[1]
                               for x, y in ((a, b), (b, a)) for r1, r2 in (revisit,)):
                revisit_loops += 1
        row.update(loops_true=true, loops_false=false)
        if revisit:
            row["revisit"] = revisit_loops
    return row


def run_barymap(barymap, scans, kept, out, sets):
    args = [barymap, "map", scans, "-o", out, "--quiet"]
    for s in sets:
        args += ["--set", s]
    start = time.monotonic()
    proc = subprocess.run(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.monotonic() - start
    if proc.returncode not in (0, 3) or not os.path.exists(os.path.join(out, "report.json")):
        print(f"barymap map failed (exit {proc.returncode}): {' '.join(args)}\n{proc.stderr}", file=sys.stderr)
        return None
    report = json.load(open(os.path.join(out, "report.json")))
    est = read_kitti(os.path.join(out, "poses_kitti.txt"))
    # Loop attempts name scans of the (thinned) folder by index: back to the original numbering.
    loops = [(kept[a["query_scan"]], kept[a["candidate_scan"]]) for a in report["loops"]["attempts"] if a["accepted"]]
    ranges = report.get("degraded_scan_ranges", []), report.get("lost_scan_ranges", [])
    return est, loops, wall, report["status"], proc.returncode, ranges


def run_kiss(scans, kept, src_dir):
    try:
        from kiss_icp.config import KISSConfig
        from kiss_icp.kiss_icp import KissICP
    except ImportError:
        return None
    names = sorted(n for n in os.listdir(scans) if n.endswith(".pcd"))
    config = KISSConfig()
    config.data.deskew = False  # no per-point times in these keyframes (deskewed already)
    if config.mapping.voxel_size is None:
        config.mapping.voxel_size = float(config.data.max_range / 100.0)
    odom = KissICP(config=config)
    start = time.monotonic()
    est = []
    for n in names:
        frame = read_pcd_xyz(os.path.join(scans, n))
        odom.register_frame(frame, np.zeros(len(frame)))
        est.append(np.array(odom.last_pose))
    return est, time.monotonic() - start


def raw_drive(a, work):
    """Raw 10 Hz 64-beam sweeps (~110k points each), ATE against the simulator's truth."""
    seq = os.path.join(work, "raw64")
    subprocess.run([a.barymap, "simulate", seq, "--route", "drive", "--beams", "64", "--scans", str(a.raw),
                    "--quiet"], check=True, stdout=subprocess.DEVNULL)
    scans = os.path.join(seq, "scans")
    truth = read_kitti(os.path.join(seq, "ground_truth_kitti.txt"))
    kept = list(range(len(truth)))
    points = len(read_pcd_xyz(os.path.join(scans, sorted(os.listdir(scans))[len(kept) // 2])))
    print(f"simulated raw drive: {len(kept)} scans of 64 beams at 10 Hz, ~{points} points each")
    out = os.path.join(a.keep or work, "raw64_map")
    shutil.rmtree(out, ignore_errors=True)
    r = run_barymap(a.barymap, scans, kept, out, a.set)
    if r is not None:
        est, _, wall, status, code, _ = r
        print(f"{'barymap raw 64-beam':<22} {ate(est, truth, kept):8.3f} {'':>60} {status + ' (' + str(code) + ')':>14} "
              f"{len(kept) / wall:8.2f}", flush=True)
    if not a.no_kiss:
        k = run_kiss(scans, kept, seq)
        if k is None:
            print("KISS-ICP: not installed (pip install kiss-icp), not run")
        else:
            print(f"{'kiss-icp raw 64-beam':<22} {ate(k[0], truth, kept):8.3f} {'':>60} {'-':>14} "
                  f"{len(kept) / k[1]:8.2f}", flush=True)


def fmt(v, spec):
    return "-" if v is None or (isinstance(v, float) and np.isnan(v)) else format(v, spec)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--barymap", default=os.path.join(ROOT, "build", "app", "barymap"))
    p.add_argument("--shared", default=os.path.normpath(os.path.join(ROOT, "..", "shared")))
    p.add_argument("--only", default="livox,ouster")
    p.add_argument("--thin", default="1,2,4")
    p.add_argument("--no-kiss", action="store_true")
    p.add_argument("--no-audit", action="store_true", help="skip the reference audit (scipy)")
    p.add_argument("--set", action="append", default=[])
    p.add_argument("--keep", help="keep each run's output folder under this folder")
    p.add_argument("--raw", type=int, default=0, metavar="SCANS",
                   help="also a simulated raw 64-beam 10 Hz drive of SCANS scans (barymap simulate)")
    a = p.parse_args()
    print(f"CPU: {cpu_name()}")
    print(f"barymap: {a.barymap} {' '.join('--set ' + s for s in a.set)}")
    cols = ["run", "ATE m", "med m", "p90 m", "off>1m", "undisputed", "ATE 122-220", "loops t/f", "revisit", "status",
            "scans/s"]
    print(f"{cols[0]:<22} {cols[1]:>8} {cols[2]:>7} {cols[3]:>7} {cols[4]:>9} {cols[5]:>10} {cols[6]:>11} "
          f"{cols[7]:>9} {cols[8]:>7} {cols[9]:>14} {cols[10]:>8}", flush=True)
    work = tempfile.mkdtemp(prefix="barymap_real_drives_")
    try:
        if a.raw:
            raw_drive(a, work)
        for name in [n for n in a.only.split(",") if n]:
            spec = SEQUENCES[name]
            src = os.path.join(a.shared, "data", "lidar", spec[0])
            if not os.path.isdir(os.path.join(src, "Scans")):
                print(f"{name}: {src} is absent, skipped")
                continue
            ref = read_kitti(os.path.join(src, "optimized_poses.txt"))
            for step in (int(s) for s in a.thin.split(",")):
                scans, kept = thinned(src, step, os.path.join(work, name))
                disputed = None
                if spec[1] and not a.no_audit:
                    pairs = [(x, y) for x, y in zip(kept, kept[1:]) if any(lo <= x and y <= hi for lo, hi in spec[1])]
                    disputed = audit_reference(src, ref, pairs)
                    if disputed is None:
                        print("reference audit: scipy is not installed (pip install scipy), not run")
                        a.no_audit = True
                    else:
                        print(f"reference audit, {name} every {step}: {len(disputed)} of {len(pairs)} scored steps "
                              f"disputed by their own scans: {sorted(b for _, b in disputed)}", flush=True)
                label = name + ("" if step == 1 else f" every {step}")
                out = os.path.join(a.keep or work, f"{name}_{step}")
                shutil.rmtree(out, ignore_errors=True)
                r = run_barymap(a.barymap, scans, kept, out, a.set)
                if r is None:
                    print(f"{'barymap ' + label:<22} failed")
                else:
                    est, loops, wall, status, code, ranges = r
                    m = score(est, ref, kept, spec, loops, disputed)
                    print(f"{'barymap ' + label:<22} {m['ate']:8.3f} {m['median']:7.3f} {m['p90']:7.3f} "
                          f"{m['off']:>4}/{m['steps']:<4} {m.get('off_undisputed', '-'):>10} "
                          f"{fmt(m.get('ate 122-220'), '11.3f')} "
                          f"{m['loops_true']:>5}/{m['loops_false']:<3} {fmt(m.get('revisit'), '7d')} "
                          f"{status + ' (' + str(code) + ')':>14} {len(kept) / wall:8.2f}", flush=True)
                    if ranges[0]:
                        print(f"{'':<22} degraded: {', '.join(ranges[0])}")
                    if ranges[1]:
                        print(f"{'':<22} lost: {', '.join(ranges[1])}")
                if a.no_kiss:
                    continue
                k = run_kiss(scans, kept, src)
                if k is None:
                    print("KISS-ICP: not installed (pip install kiss-icp), not run")
                    a.no_kiss = True
                    continue
                est, wall = k
                m = score(est, ref, kept, spec, None, disputed)
                print(f"{'kiss-icp ' + label:<22} {m['ate']:8.3f} {m['median']:7.3f} {m['p90']:7.3f} "
                      f"{m['off']:>4}/{m['steps']:<4} {m.get('off_undisputed', '-'):>10} "
                      f"{fmt(m.get('ate 122-220'), '11.3f')} {'-':>9} {'-':>7} "
                      f"{'-':>14} {len(kept) / wall:8.2f}", flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
