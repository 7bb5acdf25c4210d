"""An emulated robot run as a ROS bag: what a real robot would record (Sec. V-C), for the
bag importer's round trip (:mod:`pegexplore.robot_log.bag_import`), the example bag and users.

:func:`record_run` re-simulates an exploration run of the ``robot`` task (its config.json and
transitions.npz) action by action on ``DoublePegRobot-v0`` and records, at every physics
substep (DT = 1 ms), the bar's pose and the force-torque sensor's reading (the sensor model's
filtered wrench, :mod:`pegexplore.envs.sensor`); the replay must reproduce every stored
state exactly, or it stops. After each reset and after each action the bar rests for
``pause_s``: the pose is held and the sensor's low-pass (time constant ``ft_filter_tau``)
keeps integrating the resting contact wrench of the action's last substep, so it settles on
the value the run logs as ``force_rest_n`` / ``torque_rest_nm``. The action's record is
stamped at the end of its pause.

:func:`export_bag` writes the recording on the bag clock (``START_S`` + substeps x DT): the
pose at 100 Hz (every 10th substep), the wrench at 500 Hz (every 2nd), and one JSON record per
action with the fields of ``robot-log convert``'s row; ROS 1 for an ``--out`` ending in
``.bag``, else a ROS 2 bag folder (sqlite3 or MCAP). Written atomically.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .bag_import import BagConfig, plane_frame
from .emulation import first_reset_seed, from_exploration
from .schema import RobotLogError

__all__ = ["POSE_EVERY", "START_S", "WRENCH_EVERY", "Recording", "bag_messages", "export_bag",
           "record_run", "write_bag"]

START_S = 1_700_000_000
"""Bag time (s, ROS time) of the recording's first substep."""
POSE_EVERY = 10
"""Substeps per pose message (100 Hz at DT = 1 ms)."""
WRENCH_EVERY = 2
"""Substeps per wrench message (500 Hz)."""


@dataclasses.dataclass
class Recording:
    """One emulated run, per substep: the bar's pose and the sensor's reading."""

    pose: np.ndarray
    """(N, 3) x (m), y (m), theta (rad) after each substep."""
    wrench: np.ndarray
    """(N, 3) the sensor's fx (N), fy (N), torque (N m) after each substep."""
    ends: list[int]
    """Per action: the index of its last substep (the end of its pause)."""
    records: list[dict[str, Any]]
    """Per action: the JSON record (episode, step, action, phase, waypoint, aborted, success)."""
    dt: float
    """Seconds per substep."""


def record_run(run: str | Path, pause_s: float = 0.05) -> Recording:
    """Re-simulate the robot run in directory ``run`` and record it (module docstring)."""
    from ..envs import geometry as geo
    from ..envs import make_env
    from ..io import load_npz
    from ..rundir import read_config

    p = Path(run)
    if not (p / "config.json").is_file() or not (p / "transitions.npz").is_file():
        raise RobotLogError(f"{p}: not an exploration run (needs config.json and "
                            "transitions.npz)")
    cfg = read_config(p)
    if cfg.get("task") != "robot":
        raise RobotLogError(f"{p}: task {cfg.get('task')!r} is not the robot task")
    rows = from_exploration(p)
    raw = load_npz(p / "transitions.npz")["raw_state"]
    env = make_env("robot", max_episode_steps=int(cfg["episode_steps"]),
                   **cfg.get("env_kwargs", {}))
    base: Any = env.unwrapped
    pose: list[tuple[float, ...]] = []
    wrench: list[tuple[float, ...]] = []
    sense, sensor = base.sense, base.sensor

    def recording_sense() -> tuple[float, float]:  # the sensor, read once per substep
        out = sense()
        bar = base.world.bar
        pose.append((bar.position.x / geo.SIM_UNITS_PER_M, bar.position.y / geo.SIM_UNITS_PER_M,
                     bar.angle))
        wrench.append(tuple(sensor.wrench))
        return out

    base.sense = recording_sense
    pause = max(1, round(pause_s / geo.DT))
    gain = sensor.gain

    def rest(state: np.ndarray, resting: list[float]) -> None:
        ft = list(sensor.wrench)
        for _ in range(pause):
            ft = [y + gain * (x - y) for x, y in zip(resting, ft, strict=True)]
            pose.append(tuple(state))
            wrench.append(tuple(ft))
    env_seed = first_reset_seed(int(cfg["seed"]))
    ends, records, episode = [], [], None
    try:
        for i, row in enumerate(rows.to_dict("records")):
            if row["episode"] != episode:
                _, info = env.reset(seed=env_seed) if episode is None else env.reset()
                episode = row["episode"]
                rest(info["raw_state"], list(sensor.wrench))
            action = np.array([row["ax"], row["ay"], row["atheta"]], np.float32)
            _, _, _, _, info = env.step(action)
            if not np.array_equal(info["raw_state"], raw[i]):
                raise RobotLogError(f"{p}: the replay left the run at episode {row['episode']} "
                                    f"step {row['step']} (another environment version?)")
            rest(info["raw_state"], base.raw_wrench())
            ends.append(len(pose) - 1)
            records.append({k: row[k] for k in ("episode", "step", "phase", "waypoint")}
                           | {"action": [float(row[k]) for k in ("ax", "ay", "atheta")],
                              "aborted": bool(row["aborted"]), "success": bool(row["success"])})
    finally:
        env.close()
    return Recording(np.asarray(pose, np.float64), np.asarray(wrench, np.float64), ends,
                     records, geo.DT)


def bag_messages(rec: Recording, cfg: BagConfig) -> list[tuple[int, str, Any]]:
    """(stamp ns, topic, message) of the recording, sorted by stamp (rosbags message objects
    of the ROS 2 Humble typestore; header stamps = the bag times)."""
    from rosbags.typesys import Stores, get_typestore

    types = get_typestore(Stores.ROS2_HUMBLE).types
    origin, ex, eh, n = plane_frame(cfg)
    Time, Header = types["builtin_interfaces/msg/Time"], types["std_msgs/msg/Header"]

    def g(name: str) -> Any:
        return types[f"geometry_msgs/msg/{name}"]
    step_ns = round(rec.dt * 1e9)

    def header(ns: int) -> Any:
        return Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
                      frame_id="world")

    def stamp(k: int) -> int:
        return START_S * 1_000_000_000 + k * step_ns

    out: list[tuple[int, str, Any]] = []
    for k in range(0, len(rec.pose), POSE_EVERY):
        x, y, theta = rec.pose[k]
        pos = origin + x * ex + y * eh
        q = np.append(n * math.sin(theta / 2), math.cos(theta / 2))
        body = g("Pose")(position=g("Point")(x=pos[0], y=pos[1], z=pos[2]),
                         orientation=g("Quaternion")(x=q[0], y=q[1], z=q[2], w=q[3]))
        out.append((stamp(k), cfg.pose_topic, g("PoseStamped")(header=header(stamp(k)),
                                                               pose=body)))
    for k in range(0, len(rec.wrench), WRENCH_EVERY):
        fx, fy, tq = rec.wrench[k]
        f, t = fx * ex + fy * eh, tq * n
        out.append((stamp(k), cfg.wrench_topic, g("WrenchStamped")(
            header=header(stamp(k)), wrench=g("Wrench")(
                force=g("Vector3")(x=f[0], y=f[1], z=f[2]),
                torque=g("Vector3")(x=t[0], y=t[1], z=t[2])))))
    string = types["std_msgs/msg/String"]
    out += [(stamp(k), cfg.record_topic, string(data=json.dumps(r)))
            for k, r in zip(rec.ends, rec.records, strict=True)]
    out.sort(key=lambda m: m[0])
    return out


def write_bag(out: str | Path, msgs: list[tuple[int, str, Any]],
              storage: str = "sqlite3") -> dict[str, int]:
    """Write (bag time ns, topic, message) atomically: a ROS 1 bag for an ``out`` ending in
    ``.bag``, else a ROS 2 bag folder with ``storage`` (``sqlite3`` or ``mcap``); returns the
    message count per topic. An existing ROS 2 folder is not replaced (remove it first)."""
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    target = Path(out)
    ros1 = target.suffix.lower() == ".bag"
    if not ros1 and target.exists():
        raise RobotLogError(f"{target}: exists; remove it first (a ROS 2 bag is a folder)")
    store = get_typestore(Stores.ROS2_HUMBLE)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    topics = {m[1]: type(m[2]).__msgtype__ for m in msgs}
    try:
        path = tmp / target.name
        writer: Any = (Writer1(path) if ros1 else Writer2(
            path, version=9, storage_plugin=StoragePlugin[storage.upper()]))
        with writer:
            conns = {t: writer.add_connection(t, ty, typestore=store) for t, ty in topics.items()}
            ser = store.serialize_ros1 if ros1 else store.serialize_cdr
            for ns, topic, msg in msgs:
                writer.write(conns[topic], ns, ser(msg, topics[topic]))
        os.replace(path, target)
    finally:
        with contextlib.suppress(FileNotFoundError):
            shutil.rmtree(tmp)
    return {t: sum(m[1] == t for m in msgs) for t in topics}


def export_bag(run: str | Path, out: str | Path, cfg: BagConfig | None = None) -> dict[str, int]:
    """Write the robot run at ``run`` as a bag at ``out`` (module docstring,
    :func:`write_bag`); returns the message count per topic."""
    cfg = cfg or BagConfig()
    if Path(out).suffix.lower() != ".bag" and Path(out).exists():
        raise RobotLogError(f"{out}: exists; remove it first (a ROS 2 bag is a folder)")
    return write_bag(out, bag_messages(record_run(run, cfg.pause_s), cfg), cfg.storage)
