#!/usr/bin/env python3
"""Writes a simulated sequence (`barymap simulate` output) as ROS 2 bags, with writers that are not
barymap's: the `rosbags` package (rosbag2 folders, MCAP and SQLite storage) and the `mcap` package
(MCAP files with lz4 chunks, or with no chunks at all). What barymap reads from them is tested
against the folder they were made from (tests/rosbag2/test_rosbag2.cpp).

    write_bags.py SEQ OUT [--only NAME,...]   exit 0; exit 77 when rosbags or mcap is not installed

OUT/mcap_zstd/   rosbags, MCAP, zstd chunks: /points (PointCloud2 x y z intensity float32, t float64
                 when the scans have per-point time), /fix (NavSatFix from gnss.csv), /camera/info
                 (another type, in chunks of its own)
OUT/db3_split/   rosbags, SQLite, the scans in two .db3 files (odd and even scans: only the stamps
                 order them), /fix in the first
OUT/lz4_be.mcap  mcap, lz4 chunks, the clouds in big-endian CDR
OUT/loose.mcap   mcap, no chunks, no summary's chunk index
OUT/nosummary.mcap  mcap, zstd chunks, no summary section at all (summary start 0 in the footer)
OUT/cut.mcap     OUT/mcap_zstd's file cut at 70 %: a recording that stopped, no summary
OUT/livox.mcap   mcap, the scans as livox_ros_driver2/msg/CustomMsg (offset_time in ns)
"""
import os
import shutil
import struct
import sys

try:
    import numpy as np
    from mcap.writer import CompressionType, IndexType, Writer as McapWriter
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg
except ImportError as e:  # the test skips, naming what is missing
    print(f"write_bags.py: {e} (pip install rosbags mcap)")
    sys.exit(77)

LIVOX_MSGS = {
    "livox_ros_driver2/msg/CustomPoint": "uint32 offset_time\nfloat32 x\nfloat32 y\nfloat32 z\n"
                                         "uint8 reflectivity\nuint8 tag\nuint8 line\n",
    "livox_ros_driver2/msg/CustomMsg": "std_msgs/Header header\nuint64 timebase\nuint32 point_num\n"
                                       "uint8 lidar_id\nuint8[3] rsvd\nCustomPoint[] points\n",
}


def read_pcd(path):
    """x y z intensity (float32) and t (float64) or None, from barymap's binary PCD scans."""
    with open(path, "rb") as f:
        header = {}
        while True:
            line = f.readline().decode().strip()
            key, _, value = line.partition(" ")
            header[key] = value.split()
            if key == "DATA":
                break
        fields, sizes = header["FIELDS"], [int(s) for s in header["SIZE"]]
        n = int(header["POINTS"][0])
        dtype = np.dtype([(name, "<f4" if size == 4 else "<f8") for name, size in zip(fields, sizes)])
        data = np.frombuffer(f.read(n * dtype.itemsize), dtype=dtype)
    xyzi = np.stack([data["x"], data["y"], data["z"], data["intensity"]], axis=1).astype(np.float32)
    return xyzi, (data["t"].astype(np.float64) if "t" in fields else None)


class LazyScans:
    """The scans read when used, one held at a time: a drive of gigabytes fits in memory."""

    def __init__(self, paths):
        self.paths, self.last = paths, (None, None)

    def __getitem__(self, k):
        if self.last[0] != k:
            self.last = (k, read_pcd(self.paths[k]))
        return self.last[1]


def stamp(ts, seconds):
    whole = int(np.floor(seconds))
    nsec = int(round((seconds - whole) * 1e9))
    if nsec >= 1_000_000_000:
        whole, nsec = whole + 1, nsec - 1_000_000_000
    return ts.types["builtin_interfaces/msg/Time"](sec=whole, nanosec=nsec)


def header(ts, seconds):
    return ts.types["std_msgs/msg/Header"](stamp=stamp(ts, seconds), frame_id="lidar")


def cloud_msg(ts, seconds, xyzi, t):
    Field = ts.types["sensor_msgs/msg/PointField"]
    fields = [Field(name=n, offset=4 * k, datatype=7, count=1) for k, n in enumerate(["x", "y", "z", "intensity"])]
    if t is None:
        data = xyzi.tobytes()
        step = 16
    else:
        fields.append(Field(name="t", offset=16, datatype=8, count=1))
        rec = np.zeros(len(xyzi), dtype=[("p", "<f4", 4), ("t", "<f8")])
        rec["p"], rec["t"] = xyzi, t
        data = rec.tobytes()
        step = 24
    return ts.types["sensor_msgs/msg/PointCloud2"](
        header=header(ts, seconds), height=1, width=len(xyzi), fields=fields, is_bigendian=False,
        point_step=step, row_step=step * len(xyzi), data=np.frombuffer(data, dtype=np.uint8), is_dense=False)


def livox_msg(ts, seconds, xyzi, t):
    Point = ts.types["livox_ros_driver2/msg/CustomPoint"]
    t0 = float(t.min()) if t is not None else seconds
    offsets = np.round((t - t0) * 1e9).astype(np.uint32) if t is not None else np.zeros(len(xyzi), np.uint32)
    points = [Point(offset_time=int(o), x=float(p[0]), y=float(p[1]), z=float(p[2]),
                    reflectivity=int(min(255, max(0, p[3]))), tag=0, line=0) for p, o in zip(xyzi, offsets)]
    return ts.types["livox_ros_driver2/msg/CustomMsg"](
        header=header(ts, seconds), timebase=int(t0 * 1e9), point_num=len(points), lidar_id=0,
        rsvd=np.zeros(3, dtype=np.uint8), points=points)


def fix_msg(ts, seconds, lat, lon, alt, sh, sv):
    status = ts.types["sensor_msgs/msg/NavSatStatus"](status=0, service=1)
    cov = np.array([sh * sh, 0, 0, 0, sh * sh, 0, 0, 0, sv * sv], dtype=np.float64)
    return ts.types["sensor_msgs/msg/NavSatFix"](
        header=header(ts, seconds), status=status, latitude=lat, longitude=lon, altitude=alt,
        position_covariance=cov, position_covariance_type=2)


def camera_info(ts, seconds):
    T = ts.types["sensor_msgs/msg/CameraInfo"]
    RoI = ts.types["sensor_msgs/msg/RegionOfInterest"]
    return T(header=header(ts, seconds), height=480, width=640, distortion_model="plumb_bob",
             d=np.zeros(5), k=np.eye(3).ravel(), r=np.eye(3).ravel(), p=np.zeros(12), binning_x=0, binning_y=0,
             roi=RoI(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))


def main():
    seq, out = sys.argv[1], sys.argv[2]
    only = sys.argv[4].split(",") if len(sys.argv) > 4 and sys.argv[3] == "--only" else None

    def wanted(name):
        return only is None or name in only
    ts = get_typestore(Stores.ROS2_HUMBLE)
    ts.register(get_types_from_msg(LIVOX_MSGS["livox_ros_driver2/msg/CustomPoint"], "livox_ros_driver2/msg/CustomPoint"))
    ts.register(get_types_from_msg(LIVOX_MSGS["livox_ros_driver2/msg/CustomMsg"], "livox_ros_driver2/msg/CustomMsg"))
    names = sorted(n for n in os.listdir(os.path.join(seq, "scans")) if n.endswith(".pcd"))
    times = [float(x) for x in open(os.path.join(seq, "times.txt")).read().split()]
    scans = LazyScans([os.path.join(seq, "scans", n) for n in names])
    fixes = []
    if os.path.exists(os.path.join(seq, "gnss.csv")):
        for line in open(os.path.join(seq, "gnss.csv")).read().splitlines()[1:]:
            fixes.append([float(v) for v in line.split(",")])
    os.makedirs(out, exist_ok=True)
    ns = lambda s: int(round(s * 1e9))

    if wanted("mcap_zstd"):
        # rosbags, MCAP with zstd chunks.
        path = os.path.join(out, "mcap_zstd")
        shutil.rmtree(path, ignore_errors=True)
        w = Writer(path, version=8, storage_plugin=StoragePlugin.MCAP)
        w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        with w:
            pts = w.add_connection("/points", "sensor_msgs/msg/PointCloud2", typestore=ts)
            fix = w.add_connection("/fix", "sensor_msgs/msg/NavSatFix", typestore=ts)
            cam = w.add_connection("/camera/info", "sensor_msgs/msg/CameraInfo", typestore=ts)
            events = [(ns(t), 0, k) for k, t in enumerate(times)] + [(ns(f[0]), 1, k) for k, f in enumerate(fixes)]
            for when, kind, k in sorted(events):
                if kind == 0:
                    w.write(pts, when, ts.serialize_cdr(cloud_msg(ts, times[k], *scans[k]), "sensor_msgs/msg/PointCloud2"))
                    w.write(cam, when, ts.serialize_cdr(camera_info(ts, times[k]), "sensor_msgs/msg/CameraInfo"))
                else:
                    w.write(fix, when, ts.serialize_cdr(fix_msg(ts, *fixes[k]), "sensor_msgs/msg/NavSatFix"))

    if wanted("db3_split"):
        # rosbags, SQLite: odd scans in one file, even scans in another.
        path = os.path.join(out, "db3_split")
        shutil.rmtree(path, ignore_errors=True)
        parts = []
        for part in (0, 1):
            p = os.path.join(out, f"db3_part{part}")
            shutil.rmtree(p, ignore_errors=True)
            with Writer(p, version=8) as w:
                pts = w.add_connection("/points", "sensor_msgs/msg/PointCloud2", typestore=ts)
                if part == 0:
                    fix = w.add_connection("/fix", "sensor_msgs/msg/NavSatFix", typestore=ts)
                    for f in fixes:
                        w.write(fix, ns(f[0]), ts.serialize_cdr(fix_msg(ts, *f), "sensor_msgs/msg/NavSatFix"))
                for k in range(1 - part, len(times), 2):
                    w.write(pts, ns(times[k]), ts.serialize_cdr(cloud_msg(ts, times[k], *scans[k]),
                                                                "sensor_msgs/msg/PointCloud2"))
            parts.append(p)
        os.makedirs(path)
        files = []
        for part, p in enumerate(parts):
            db = [n for n in os.listdir(p) if n.endswith(".db3")][0]
            shutil.move(os.path.join(p, db), os.path.join(path, f"db3_split_{part}.db3"))
            files.append(f"db3_split_{part}.db3")
        meta = open(os.path.join(parts[0], "metadata.yaml")).read()
        first = [line for line in meta.splitlines() if line.strip().startswith("- ") and ".db3" in line][0]
        indent = first[:first.index("-")]
        meta = meta.replace(first, "\n".join(f"{indent}- {f}" for f in files))
        open(os.path.join(path, "metadata.yaml"), "w").write(meta)
        for p in parts:
            shutil.rmtree(p)

    # mcap: lz4 chunks and big-endian CDR; then no chunks at all; then Livox CustomMsg.
    def mcap_file(name, compression, chunked, msgtype, make, little_endian=True, summary=True):
        with open(os.path.join(out, name), "wb") as f:
            extra = {} if summary else dict(index_types=IndexType.NONE, repeat_channels=False, repeat_schemas=False,
                                            use_statistics=False, use_summary_offsets=False)
            m = McapWriter(f, compression=compression, use_chunking=chunked, chunk_size=1 << 20, **extra)
            m.start(profile="ros2", library="write_bags.py")
            schema = m.register_schema(name=msgtype, encoding="ros2msg",
                                       data=LIVOX_MSGS.get(msgtype, "").encode())
            channel = m.register_channel(topic="/points", message_encoding="cdr", schema_id=schema)
            for k, t in enumerate(times):
                data = ts.serialize_cdr(make(ts, t, *scans[k]), msgtype, little_endian=little_endian)
                m.add_message(channel_id=channel, log_time=ns(t), publish_time=ns(t), data=bytes(data), sequence=k)
            m.finish()

    if wanted("lz4_be.mcap"):
        mcap_file("lz4_be.mcap", CompressionType.LZ4, True, "sensor_msgs/msg/PointCloud2", cloud_msg, little_endian=False)
    if wanted("loose.mcap"):
        mcap_file("loose.mcap", CompressionType.NONE, False, "sensor_msgs/msg/PointCloud2", cloud_msg)
    if wanted("nosummary.mcap"):
        mcap_file("nosummary.mcap", CompressionType.ZSTD, True, "sensor_msgs/msg/PointCloud2", cloud_msg, summary=False)
    if wanted("livox.mcap"):
        mcap_file("livox.mcap", CompressionType.ZSTD, True, "livox_ros_driver2/msg/CustomMsg", livox_msg)

    if wanted("cut.mcap") and wanted("mcap_zstd"):
        src = [n for n in os.listdir(os.path.join(out, "mcap_zstd")) if n.endswith(".mcap")][0]
        data = open(os.path.join(out, "mcap_zstd", src), "rb").read()
        open(os.path.join(out, "cut.mcap"), "wb").write(data[:int(len(data) * 0.7)])
    print(f"write_bags.py: {len(times)} scans, {len(fixes)} fixes -> {out}")


if __name__ == "__main__":
    main()
