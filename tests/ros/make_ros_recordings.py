#!/usr/bin/env python3
"""Rewrite a bodyload-schema recording as ROS recordings, with writers independent of bodyload.

    python3 make_ros_recordings.py IN.mcap OUT_DIR

IN.mcap holds bodyload's own JSON channels (bodyload.MarkerFrame, bodyload.ForcePlateSample,
foxglove.FrameTransforms) and metadata records. OUT_DIR receives the same motion as:

  bag.bag            ROS 1 bag (rosbags' rosbag1 writer, lz4 chunks; ROS 1 serialisation by
                     rosbags): one geometry_msgs/PointStamped topic per marker
                     (/mocap/<name>/point), geometry_msgs/WrenchStamped per plate
                     (/force_plate/<id>/wrench, frame_id = plate id), tf2_msgs/TFMessage on /tf,
                     and the metadata records as std_msgs/String JSON on /bodyload/metadata.
  ros2_markers.mcap  ROS 2 MCAP (mcap-ros2-support's writer and CDR encoder, schema text by
                     rosbags for ROS 2 Humble): visualization_msgs/MarkerArray (text = marker
                     name), WrenchStamped, TFMessage; MCAP metadata records.
  ros2_mocap.mcap    as above with mocap4r2_msgs/Markers (marker_name, translation).
  rosbag2/          a rosbag2 recording (rosbags' rosbag2 writer, MCAP storage, rosbags' own CDR
                     serialiser): PointStamped per marker, WrenchStamped, TFMessage, metadata
                     on /bodyload/metadata as in the bag; the MCAP file is rosbag2/rosbag2.mcap.
  ros1_vicon.mcap    ROS 1 messages in MCAP (mcap-ros1-support's writer, genpy classes generated
                     from the definition text): vicon_bridge/Markers in MILLIMETRES (as
                     vicon_bridge publishes), WrenchStamped, TFMessage; MCAP metadata records.

Every header.stamp and log time is the input message's log time; values are copied as float64
(the mm file multiplies by 1000). Needs: pip install mcap rosbags mcap-ros2-support
mcap-ros1-support.
"""

import json
import sys
from pathlib import Path

try:
    from mcap.reader import make_reader
    from mcap_ros1._vendor.genpy.dynamic import generate_dynamic
    from mcap_ros1.writer import Writer as Ros1McapWriter
    from mcap_ros2.writer import Writer as Ros2McapWriter
    from rosbags.rosbag1 import Writer as BagWriter
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Rosbag2Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
except ImportError as e:  # the test prints this and fails
    sys.stderr.write(
        f"missing Python package ({e}); install with: "
        "pip install mcap rosbags mcap-ros2-support mcap-ros1-support\n"
    )
    sys.exit(3)

MARKER_FRAME = "bodyload.MarkerFrame"
PLATE = "bodyload.ForcePlateSample"
POSES = "foxglove.FrameTransforms"

SEP = "=" * 80 + "\n"

MOCAP4R2_MARKERS = (
    "std_msgs/Header header\nuint32 frame_number\nmocap4r2_msgs/Marker[] markers\n"
    + SEP
    + "MSG: mocap4r2_msgs/Marker\nint8 USE_INDEX = 0\nint8 USE_NAME = 1\nint8 id_type\n"
    "int32 marker_index\nstring marker_name\ngeometry_msgs/Point translation\n"
    + SEP
    + "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
    + SEP
    + "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
    + SEP
    + "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
)
VICON_MARKERS = (
    "Header header\nuint32 frame_number\nvicon_bridge/Marker[] markers\n"
    + SEP
    + "MSG: vicon_bridge/Marker\nstring marker_name\nstring subject_name\nstring segment_name\n"
    "geometry_msgs/Point translation\nbool occluded\n"
)


def read_input(path):
    """(markers, plates, poses, metadata): lists of (t_ns, payload) in file order."""
    markers, plates, poses, metadata = [], [], [], []
    with open(path, "rb") as f:
        reader = make_reader(f)
        for name, rec in ((m.name, m.metadata) for m in reader.iter_metadata()):
            metadata.append((name, dict(rec)))
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, msg in reader.iter_messages(log_time_order=True):
            body = json.loads(msg.data)
            if schema.name == MARKER_FRAME:
                markers.append((msg.log_time, body))
            elif schema.name == PLATE:
                plates.append((msg.log_time, body))
            elif schema.name == POSES:
                poses.append((msg.log_time, body))
    return markers, plates, poses, metadata


def split_ns(t):
    return t // 1_000_000_000, t % 1_000_000_000


def ros1_typestore():
    """ROS 1 Noetic types, plus tf2_msgs/TFMessage (not in rosbags' Noetic store)."""
    ts = get_typestore(Stores.ROS1_NOETIC)
    if "tf2_msgs/msg/TFMessage" not in ts.types:
        ts.register(
            get_types_from_msg("geometry_msgs/TransformStamped[] transforms\n", "tf2_msgs/msg/TFMessage")
        )
    return ts


def write_bag(out, markers, plates, poses, metadata, ros2=False):
    ts = get_typestore(Stores.ROS2_HUMBLE) if ros2 else ros1_typestore()
    T = ts.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Point, Vector3 = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Vector3"]

    def header(t, frame="world"):
        s, n = split_ns(t)
        if ros2:
            return Header(stamp=Time(sec=s, nanosec=n), frame_id=frame)
        return Header(seq=0, stamp=Time(sec=s, nanosec=n), frame_id=frame)

    if ros2:
        import shutil

        shutil.rmtree(out, ignore_errors=True)
        w = Rosbag2Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
        serialize = ts.serialize_cdr
    else:
        out.unlink(missing_ok=True)
        w = BagWriter(out)
        w.set_compression(BagWriter.CompressionFormat.LZ4)
        serialize = ts.serialize_ros1
    conns = {}

    def conn(topic, typ):
        if topic not in conns:
            conns[topic] = w.add_connection(topic, typ, typestore=ts)
        return conns[topic]

    with w:
        first = min(t for t, _ in markers + plates + poses)
        for name, rec in metadata:
            c = conn("/bodyload/metadata", "std_msgs/msg/String")
            m = T["std_msgs/msg/String"](data=json.dumps({"name": name, "metadata": rec}))
            w.write(c, first, serialize(m, "std_msgs/msg/String"))
        msgs = []
        for t, frame in markers:
            for name, p in frame.items():
                if p is None:
                    continue
                m = T["geometry_msgs/msg/PointStamped"](
                    header=header(t), point=Point(x=p["x"], y=p["y"], z=p["z"])
                )
                msgs.append((t, f"/mocap/{name}/point", "geometry_msgs/msg/PointStamped", m))
        for t, s in plates:
            m = T["geometry_msgs/msg/WrenchStamped"](
                header=header(t, s["plate"]),
                wrench=T["geometry_msgs/msg/Wrench"](
                    force=Vector3(**s["force"]), torque=Vector3(**s["moment"])
                ),
            )
            msgs.append((t, f"/force_plate/{s['plate']}/wrench", "geometry_msgs/msg/WrenchStamped", m))
        for t, body in poses:
            m = T["tf2_msgs/msg/TFMessage"](transforms=[tf_ros(T, header, t, x) for x in body["transforms"]])
            msgs.append((t, "/tf", "tf2_msgs/msg/TFMessage", m))
        # A recorder writes in arrival order, not per topic: interleave by time.
        for t, topic, typ, m in sorted(msgs, key=lambda x: x[0]):
            w.write(conn(topic, typ), t, serialize(m, typ))


def tf_ros(T, header, t, x):
    return T["geometry_msgs/msg/TransformStamped"](
        header=header(t, x["parent_frame_id"]),
        child_frame_id=x["child_frame_id"],
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](**x["translation"]),
            rotation=T["geometry_msgs/msg/Quaternion"](**x["rotation"]),
        ),
    )


def stamp2(t):
    s, n = split_ns(t)
    return {"sec": s, "nanosec": n}


def write_ros2(out, markers, plates, poses, metadata, flavour):
    ts = get_typestore(Stores.ROS2_HUMBLE)
    defs = {
        name: ts.generate_msgdef(name, ros_version=2)[0]
        for name in [
            "geometry_msgs/msg/WrenchStamped",
            "tf2_msgs/msg/TFMessage",
            "visualization_msgs/msg/MarkerArray",
        ]
    }
    with open(out, "wb") as f:
        w = Ros2McapWriter(f)
        sch = {n.replace("/msg/", "/"): w.register_msgdef(n, d) for n, d in defs.items()}
        sch["mocap4r2_msgs/Markers"] = w.register_msgdef("mocap4r2_msgs/msg/Markers", MOCAP4R2_MARKERS)
        for name, rec in metadata:
            w.add_metadata(name, rec)
        msgs = []
        for k, (t, frame) in enumerate(markers):
            present = [(n, p) for n, p in frame.items() if p is not None]
            hdr = {"stamp": stamp2(t), "frame_id": "world"}
            if flavour == "markerarray":
                arr = [marker_msg(hdr, i, n, p) for i, (n, p) in enumerate(present)]
                msgs.append((t, "/mocap/markers", "visualization_msgs/MarkerArray", {"markers": arr}))
            else:
                arr = [
                    {"id_type": 1, "marker_index": i, "marker_name": n, "translation": p}
                    for i, (n, p) in enumerate(present)
                ]
                body = {"header": hdr, "frame_number": k, "markers": arr}
                msgs.append((t, "/markers", "mocap4r2_msgs/Markers", body))
        for t, s in plates:
            body = {
                "header": {"stamp": stamp2(t), "frame_id": s["plate"]},
                "wrench": {"force": s["force"], "torque": s["moment"]},
            }
            msgs.append((t, f"/force_plate/{s['plate']}/wrench", "geometry_msgs/WrenchStamped", body))
        for t, body in poses:
            tfs = [
                {
                    "header": {"stamp": stamp2(t), "frame_id": x["parent_frame_id"]},
                    "child_frame_id": x["child_frame_id"],
                    "transform": {"translation": x["translation"], "rotation": x["rotation"]},
                }
                for x in body["transforms"]
            ]
            msgs.append((t, "/tf", "tf2_msgs/TFMessage", {"transforms": tfs}))
        for t, topic, typ, body in sorted(msgs, key=lambda x: x[0]):
            w.write_message(topic, sch[typ], body, log_time=t, publish_time=t)
        w.finish()


def marker_msg(hdr, i, name, p):
    zero = {"sec": 0, "nanosec": 0}
    return {
        "header": hdr,
        "ns": "mocap",
        "id": i,
        "type": 2,  # SPHERE
        "action": 0,  # ADD
        "pose": {"position": p, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
        "scale": {"x": 0.014, "y": 0.014, "z": 0.014},
        "color": {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0},
        "lifetime": zero,
        "frame_locked": False,
        "points": [],
        "colors": [],
        "texture_resource": "",
        "texture": {"header": hdr, "format": "", "data": []},
        "uv_coordinates": [],
        "text": name,
        "mesh_resource": "",
        "mesh_file": {"filename": "", "data": []},
        "mesh_use_embedded_materials": False,
    }


def write_ros1_mcap(out, markers, plates, poses, metadata):
    ts = ros1_typestore()
    classes = {}
    for name, text in [
        ("geometry_msgs/WrenchStamped", ts.generate_msgdef("geometry_msgs/msg/WrenchStamped")[0]),
        ("tf2_msgs/TFMessage", ts.generate_msgdef("tf2_msgs/msg/TFMessage")[0]),
        (
            "vicon_bridge/Markers",
            VICON_MARKERS
            + SEP
            + "MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n"
            + SEP
            + "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n",
        ),
    ]:
        classes.update(generate_dynamic(name, text))
    C = classes
    from mcap_ros1._vendor.genpy.rostime import Time

    def header(t, frame="world"):
        s, n = split_ns(t)
        return C["std_msgs/Header"](seq=0, stamp=Time(s, n), frame_id=frame)

    with open(out, "wb") as f:
        w = Ros1McapWriter(f)
        for name, rec in metadata:
            w.add_metadata(name, rec)
        msgs = []
        for k, (t, frame) in enumerate(markers):
            arr = [
                C["vicon_bridge/Marker"](
                    marker_name=n,
                    subject_name="subject",
                    segment_name="",
                    translation=C["geometry_msgs/Point"](
                        x=p["x"] * 1000.0, y=p["y"] * 1000.0, z=p["z"] * 1000.0
                    ),
                    occluded=False,
                )
                for n, p in frame.items()
                if p is not None
            ]
            msgs.append((t, "/vicon/markers", C["vicon_bridge/Markers"](header=header(t), frame_number=k, markers=arr)))
        for t, s in plates:
            V = C["geometry_msgs/Vector3"]
            m = C["geometry_msgs/WrenchStamped"](
                header=header(t, s["plate"]),
                wrench=C["geometry_msgs/Wrench"](force=V(**s["force"]), torque=V(**s["moment"])),
            )
            msgs.append((t, f"/force_plate/{s['plate']}/wrench", m))
        for t, body in poses:
            tfs = [
                C["geometry_msgs/TransformStamped"](
                    header=header(t, x["parent_frame_id"]),
                    child_frame_id=x["child_frame_id"],
                    transform=C["geometry_msgs/Transform"](
                        translation=C["geometry_msgs/Vector3"](**x["translation"]),
                        rotation=C["geometry_msgs/Quaternion"](**x["rotation"]),
                    ),
                )
                for x in body["transforms"]
            ]
            msgs.append((t, "/tf", C["tf2_msgs/TFMessage"](transforms=tfs)))
        for t, topic, m in sorted(msgs, key=lambda x: x[0]):
            w.write_message(topic, m, log_time=t, publish_time=t)
        w.finish()


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    src, out = Path(sys.argv[1]), Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    data = read_input(src)
    write_bag(out / "bag.bag", *data)
    write_bag(out / "rosbag2", *data, ros2=True)
    write_ros2(out / "ros2_markers.mcap", *data, flavour="markerarray")
    write_ros2(out / "ros2_mocap.mcap", *data, flavour="mocap4r2")
    write_ros1_mcap(out / "ros1_vicon.mcap", *data)


if __name__ == "__main__":
    main()
