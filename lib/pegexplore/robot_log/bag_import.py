"""Robot logs from ROS bags: import a ROS 1 ``.bag`` or a ROS 2 bag (sqlite3 or MCAP) into the
robot-log schema of :mod:`pegexplore.robot_log.schema` (Sec. V-C's robot run, claims C11/C12).

:func:`import_bag` turns the end effector's poses, the wrist sensor's wrenches and the
exploration node's per-action records into one validated row per action (``source =
"robot"``), with ``rosbags`` (pure Python). docs/robot-bags.md describes the topics, the JSON
record, the windows and the errors; :mod:`pegexplore.robot_log.bag_export` writes such bags.

Projection: the task is planar (the paper's x, height y and rotation theta, Sec. V-C). The
config names the world axes along the plane's x (``plane_x_axis``, e_x) and height
(``plane_height_axis``, e_h); the plane normal is n = e_x x e_h. A pose at position p with
rotation R gives x = (p - origin) . e_x, y = (p - origin) . e_h and
theta = atan2(e_h . R e_x, e_x . R e_x) (the rotation about n, counter-clockwise seen
against n). A wrench (F, tau), expressed in the pose's world frame, gives the force |F| and
the torque tau . n.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd

from ..config import require
from .emulation import RobotLogConfig
from .io import load_robot_log
from .schema import RobotLogError, validate_frame

__all__ = ["POSE_TYPES", "BagConfig", "import_bag", "is_bag", "load_log",
           "plane_frame"]

Axis = Literal["x", "y", "z", "-x", "-y", "-z"]
POSE_TYPES = ("geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/TransformStamped")
"""Message types the pose topic may have."""
WRENCH_TYPE = "geometry_msgs/msg/WrenchStamped"
RECORD_TYPE = "std_msgs/msg/String"
RECORD_KEYS = {"episode": int, "action": list, "phase": str, "aborted": bool, "success": bool}
"""Required fields of the JSON action record and their JSON types (``step`` and ``waypoint``,
integers, are optional)."""


@dataclasses.dataclass(frozen=True)
class BagConfig(RobotLogConfig):
    """Options of ``pegexplore robot-log`` including ``import`` and ``export-bag``."""

    pose_topic: str = "/pose"
    """import/export-bag: the end effector's pose (PoseStamped or TransformStamped)."""
    wrench_topic: str = "/wrench"
    """import/export-bag: the wrist force-torque sensor (WrenchStamped, in the pose's frame)."""
    record_topic: str = "/exploration/action"
    """import/export-bag: one std_msgs/String per action holding the JSON record."""
    plane_x_axis: Axis = "x"
    """The world axis along the plane's x (the bar's lateral motion)."""
    plane_height_axis: Axis = "z"
    """The world axis along the plane's height y (up)."""
    origin_m: tuple[float, ...] = (0.0, 0.0, 0.0)
    """World position (m) of the plane's origin: the centre of the object's top face."""
    rest_window_s: float = 0.01
    """import: the resting force and torque are the mean wrench over this last part of each
    action's window (the last sample when no sample falls in it)."""
    max_gap_s: float = 0.1
    """import: largest allowed gap (s) between consecutive pose or wrench messages, and
    between an action's end and the last pose and wrench before it."""
    header_stamps: bool = True
    """import: time pose and wrench messages by their header stamps (false: by the bag's
    receive times); records are always timed by the bag."""
    force_threshold_n: float = 0.0
    """import: the guard's force threshold to log with the rows (0: not logged)."""
    torque_threshold_nm: float = 0.0
    """import: the guard's torque threshold (0: not logged; both or neither)."""
    pause_s: float = 0.05
    """export-bag: the rest after each action (and each reset) before its record, in which
    the emulated sensor's low-pass settles on the resting wrench."""
    storage: Literal["sqlite3", "mcap"] = "sqlite3"
    """export-bag: the storage of a ROS 2 bag (an --out without the .bag suffix)."""

    def check(self) -> None:
        super().check()
        require(self.plane_x_axis[-1] != self.plane_height_axis[-1], "plane_height_axis",
                f"an axis other than plane_x_axis ({self.plane_x_axis!r})",
                self.plane_height_axis)
        require(len(self.origin_m) == 3, "origin_m", "3 numbers (x, y, z)", self.origin_m)
        for name in ("rest_window_s", "max_gap_s", "pause_s"):
            require(getattr(self, name) > 0, name, "a positive number", getattr(self, name))
        require(self.force_threshold_n >= 0, "force_threshold_n", ">= 0",
                self.force_threshold_n)
        require(self.torque_threshold_nm >= 0, "torque_threshold_nm", ">= 0",
                self.torque_threshold_nm)
        require((self.force_threshold_n > 0) == (self.torque_threshold_nm > 0),
                "torque_threshold_nm", "set together with force_threshold_n (both or neither)",
                self.torque_threshold_nm)


def _unit(axis: str) -> np.ndarray:
    v = np.zeros(3)
    v["xyz".index(axis[-1])] = -1.0 if axis.startswith("-") else 1.0
    return v


def plane_frame(cfg: BagConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(origin, e_x, e_h, n): the plane's origin and unit axes in the world frame."""
    ex, eh = _unit(cfg.plane_x_axis), _unit(cfg.plane_height_axis)
    return np.asarray(cfg.origin_m, np.float64), ex, eh, np.cross(ex, eh)


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate v (3,) by each unit quaternion of q (N, 4: x, y, z, w)."""
    u, w = q[:, :3], q[:, 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def project(pos: np.ndarray, quat: np.ndarray, cfg: BagConfig) -> np.ndarray:
    """World positions (N, 3) and quaternions (N, 4: x, y, z, w) -> (N, 3) plane x, y, theta
    (the module docstring's projection)."""
    origin, ex, eh, _ = plane_frame(cfg)
    norm = np.linalg.norm(quat, axis=1, keepdims=True)
    r = _rotate(quat / np.where(norm > 0, norm, 1.0), ex)
    return np.column_stack([(pos - origin) @ ex, (pos - origin) @ eh,
                            np.arctan2(r @ eh, r @ ex)])


# ---------------------------------------------------------------------------------------------
# Reading the bag
# ---------------------------------------------------------------------------------------------
def _fmt_t(ns: int) -> str:
    return f"{ns * 1e-9:.6f} s"


def _stamp(msg: Any) -> int:
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


def _values(msg: Any) -> Any:
    """What a row needs of a message: a pose's position and quaternion (x, y, z, w), a
    wrench's force and torque, a record's text."""
    if hasattr(msg, "data"):
        return msg.data
    if hasattr(msg, "wrench"):
        f, t = msg.wrench.force, msg.wrench.torque
        return (f.x, f.y, f.z, t.x, t.y, t.z)
    p, q = ((msg.transform.translation, msg.transform.rotation) if hasattr(msg, "transform")
            else (msg.pose.position, msg.pose.orientation))
    return (p.x, p.y, p.z, q.x, q.y, q.z, q.w)


def _read_topics(path: Path, cfg: BagConfig) -> dict[str, tuple[list[int], list[Any]]]:
    """Topic -> (stamps in ns, :func:`_values` of each message) of the three topics; checks
    the topics, their types and their stamps."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    wanted = {cfg.pose_topic: POSE_TYPES, cfg.wrench_topic: (WRENCH_TYPE,),
              cfg.record_topic: (RECORD_TYPE,)}
    out: dict[str, tuple[list[int], list[Any]]] = {t: ([], []) for t in wanted}
    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            types = {c.topic: c.msgtype for c in reader.connections}
            for topic, ok in wanted.items():
                if topic not in types:
                    raise RobotLogError(f"no topic {topic!r} (the bag has: "
                                        f"{', '.join(sorted(types)) or 'no topics'})")
                if types[topic] not in ok:
                    raise RobotLogError(f"topic {topic!r} has message type {types[topic]!r}, "
                                        f"which cannot be read as {' or '.join(ok)}")
            conns = [c for c in reader.connections if c.topic in wanted]
            for conn, t, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, conn.msgtype)
                use_header = cfg.header_stamps and conn.topic != cfg.record_topic
                out[conn.topic][0].append(_stamp(msg) if use_header else int(t))
                out[conn.topic][1].append(_values(msg))
    except RobotLogError:
        raise
    except Exception as e:  # rosbags, apsw, lz4, struct raise many types for a corrupt bag
        first = (str(e).strip().splitlines() or [type(e).__name__])[0][:200]
        raise RobotLogError(f"cannot read the bag (truncated or corrupt?): {first}") from None
    for topic, (stamps, _) in out.items():
        if not stamps:
            raise RobotLogError(f"topic {topic!r} has no messages")
        ts = np.asarray(stamps, np.int64)
        back = np.flatnonzero(np.diff(ts) <= 0)
        if back.size:
            i = int(back[0]) + 1
            raise RobotLogError(f"topic {topic!r}: stamps are not sorted: message {i} at "
                                f"{_fmt_t(int(ts[i]))} is not after {_fmt_t(int(ts[i - 1]))}")
        if topic != cfg.record_topic:
            gap = np.flatnonzero(np.diff(ts) > cfg.max_gap_s * 1e9)
            if gap.size:
                i = int(gap[0])
                raise RobotLogError(
                    f"topic {topic!r}: gap of {(ts[i + 1] - ts[i]) * 1e-9:.6g} s after "
                    f"{_fmt_t(int(ts[i]))} (max_gap_s = {cfg.max_gap_s:g})")
    return out


def _parse_record(text: str, ns: int) -> dict[str, Any]:
    """The JSON action record of one String message, its fields checked."""
    try:
        rec = json.loads(text)
    except json.JSONDecodeError as e:
        raise RobotLogError(f"record at {_fmt_t(ns)} is not JSON: {e}") from None
    if not isinstance(rec, dict):
        raise RobotLogError(f"record at {_fmt_t(ns)} is not a JSON object")
    for key, tp in (*RECORD_KEYS.items(), ("step", int), ("waypoint", int)):
        if key not in rec:
            if key in RECORD_KEYS:
                raise RobotLogError(f"record at {_fmt_t(ns)} has no field {key!r}")
            continue
        if not isinstance(rec[key], tp) or (tp is int and isinstance(rec[key], bool)):
            raise RobotLogError(f"record at {_fmt_t(ns)}: field {key!r} = {rec[key]!r} is not "
                                f"a JSON {tp.__name__}")
    action = rec["action"]
    if len(action) != 3 or not all(isinstance(a, int | float) for a in action):
        raise RobotLogError(f"record at {_fmt_t(ns)}: field 'action' = {action!r} is not 3 "
                            "numbers")
    return rec


def _rows(streams: dict[str, tuple[list[int], list[Any]]], cfg: BagConfig) -> pd.DataFrame:
    """One row per record (see docs/robot-bags.md for the windows)."""
    pose_t, poses = streams[cfg.pose_topic]
    wr_t, wrenches = streams[cfg.wrench_topic]
    rec_t, records = streams[cfg.record_topic]
    pt, wt, rt = (np.asarray(v, np.int64) for v in (pose_t, wr_t, rec_t))
    pose = np.asarray(poses, np.float64)
    state = project(pose[:, :3], pose[:, 3:], cfg)
    wrench = np.asarray(wrenches, np.float64)
    force, torque = wrench[:, :3], wrench[:, 3:] @ plane_frame(cfg)[3]
    gap, rest = int(cfg.max_gap_s * 1e9), round(cfg.rest_window_s * 1e9)
    t0 = min(pt[0], wt[0], rt[0])
    rows: list[dict[str, Any]] = []
    steps: dict[int, int] = {}
    prev = int(np.iinfo(np.int64).min)
    for ns, msg in zip(rt.tolist(), records, strict=True):
        rec = _parse_record(msg, ns)
        ip = int(np.searchsorted(pt, ns, side="right")) - 1
        lo, hi = (int(np.searchsorted(wt, v, side="right")) for v in (prev, ns))
        if hi <= lo:
            raise RobotLogError(f"record at {_fmt_t(ns)}: no wrench message in its window "
                                "(since the previous record)")
        for name, i, t in (("pose", ip, pt), ("wrench", hi - 1, wt)):
            if i < 0 or ns - t[i] > gap:
                raise RobotLogError(f"record at {_fmt_t(ns)}: no {name} message within "
                                    f"max_gap_s = {cfg.max_gap_s:g} before it")
        f, tq = force[lo:hi], torque[lo:hi]
        r0 = max(lo, min(int(np.searchsorted(wt, ns - rest, side="right")), hi - 1))
        ep = rec["episode"]
        steps[ep] = step = rec.get("step", steps.get(ep, -1) + 1)
        rows.append({
            "episode": ep, "step": step, "time": (ns - t0) / 1e9,
            "x_m": state[ip, 0], "y_m": state[ip, 1], "theta_rad": state[ip, 2],
            "ax": float(rec["action"][0]), "ay": float(rec["action"][1]),
            "atheta": float(rec["action"][2]),
            "force_peak_n": float(np.linalg.norm(f, axis=1).max()),
            "torque_peak_nm": float(np.abs(tq).max()),
            "force_rest_n": float(np.linalg.norm(f[r0 - lo:].mean(axis=0))),
            "torque_rest_nm": float(tq[r0 - lo:].mean()),
            "aborted": rec["aborted"], "phase": rec["phase"],
            "waypoint": rec.get("waypoint", -1), "success": rec["success"], "source": "robot",
        })
        prev = ns
    df = pd.DataFrame(rows)
    if cfg.force_threshold_n > 0:
        df = df.assign(force_threshold_n=cfg.force_threshold_n,
                       torque_threshold_nm=cfg.torque_threshold_nm)
    return df


def is_bag(path: str | Path) -> bool:
    """Whether ``path`` names a ROS 1 bag (``.bag``) or a ROS 2 bag folder."""
    p = Path(path)
    return p.suffix.lower() == ".bag" or p.is_dir()


def import_bag(path: str | Path, cfg: BagConfig | None = None) -> pd.DataFrame:
    """The robot log of a ROS 1 ``.bag`` or ROS 2 bag folder: one validated row per action
    record, ``source = "robot"``. Raises :class:`RobotLogError` with one line naming the bag
    and the problem (topic, stamp)."""
    cfg = cfg or BagConfig()
    p = Path(path)
    try:
        if not p.exists():
            raise RobotLogError("not found")
        if p.is_dir() and not (p / "metadata.yaml").is_file():
            raise RobotLogError("a folder without metadata.yaml is not a ROS 2 bag")
        if p.is_file() and p.suffix.lower() != ".bag":
            raise RobotLogError("expected a ROS 1 .bag file or a ROS 2 bag folder")
        df = _rows(_read_topics(p, cfg), cfg)
        try:
            return validate_frame(df)
        except RobotLogError as e:
            if "is aborted but" not in str(e):
                raise
            raise RobotLogError(f"{e}: with the thresholds given, the wrench topic must show "
                                "the reading that aborted (is it sampled slower than the "
                                "guard?)") from None
    except RobotLogError as e:
        raise RobotLogError(f"{p}: {e}") from None


def load_log(path: str | Path, cfg: BagConfig | None = None) -> pd.DataFrame:
    """A robot log from a bag (:func:`import_bag`) or a CSV/Parquet log (validated)."""
    return import_bag(path, cfg) if is_bag(path) else load_robot_log(path)
