"""ROS bags into the robot-log schema (pegexplore.robot_log.bag_import): a round trip through
bags written from an emulated robot run (ROS 1 and ROS 2), and one-line errors for bad bags."""

from __future__ import annotations

import dataclasses
import math
import types
from pathlib import Path

import numpy as np
import pytest

import pegexplore.cli.main as cli
from pegexplore.envs import geometry as geo
from pegexplore.robot_log import bag_export as rbe
from pegexplore.robot_log import bag_import as rb
from pegexplore.robot_log import emulation, schema
from pegexplore.robot_log import io as rlio

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "data" / "robot_example.bag"
F32 = float(np.finfo(np.float32).eps)
F64 = float(np.finfo(np.float64).eps)
IDENTICAL = ["episode", "step", "ax", "ay", "atheta", "phase", "waypoint", "aborted", "success"]


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """A short emulated robot run with contact and aborts (3 random steps, two scripted
    episodes: one aligned insertion, one whose pegs land on the object's top face)."""
    return emulation.scripted_run(tmp_path_factory.mktemp("run") / "run", random_steps=3)


@pytest.fixture(scope="module")
def recording(run):
    return rbe.record_run(run)


@pytest.fixture(scope="module")
def converted(run):
    return emulation.from_exploration(run)


def _bag_name(kind: str) -> str:
    return "run.bag" if kind == "ros1" else f"run-{kind}"


@pytest.mark.parametrize("kind", ["ros1", "sqlite3", "mcap"])
def test_round_trip_matches_convert(tmp_path, run, converted, kind):
    cfg = rb.BagConfig(storage="mcap" if kind == "mcap" else "sqlite3")
    out, log = tmp_path / _bag_name(kind), tmp_path / "log.csv"
    assert cli.main(["robot-log", "export-bag", str(run), "--out", str(out),
                     "--set", f"storage={cfg.storage}"]) == 0
    assert cli.main(["robot-log", "import", str(out), "--out", str(log)]) == 0
    imp, conv = rlio.load_robot_log(log), converted
    assert set(imp["source"]) == {"robot"} and len(imp) == len(conv)
    for c in IDENTICAL:
        np.testing.assert_array_equal(imp[c].to_numpy(), conv[c].to_numpy(), err_msg=c)
    assert conv["aborted"].any() and conv["success"].any() and (conv["force_peak_n"] > 0).any()
    # the state: the pose held during the pause after the step (theta through a quaternion)
    for c, scale in (("x_m", 0.1), ("y_m", 0.1), ("theta_rad", math.pi)):
        np.testing.assert_allclose(imp[c], conv[c], rtol=0, atol=16 * F64 * scale, err_msg=c)
    # peaks: every other substep's reading is published (500 Hz of the 1 kHz sensor). The
    # low-pass y_k = (1 - g) y_(k-1) + g x_k (g = DT / (tau + DT)) falls by at most the share g
    # from the peak substep to the next one while the contact wrench does not reverse, so the
    # sampled peak lies in [(1 - g) peak, peak]; the pause after the step can add readings
    # between the last one and the resting wrench, so the upper end is max(peak, rest).
    g = geo.DT / (geo.FT_FILTER_TAU + geo.DT)
    for peak, rest in (("force_peak_n", "force_rest_n"), ("torque_peak_nm", "torque_rest_nm")):
        top = np.maximum(conv[peak], conv[rest].abs())
        assert (imp[peak] >= (1 - g) * conv[peak] * (1 - 4 * F64)).all(), peak
        assert (imp[peak] <= top * (1 + 4 * F32)).all(), peak
    # rest: the mean over the last rest_window_s of the pause, in which the low-pass has
    # converged on the resting wrench x up to (1 - g)^k |y_end - x| <= (1 - g)^k (peak + rest),
    # k = (pause - window) / DT substeps; the run stores the resting wrench as float32
    k = (cfg.pause_s - cfg.rest_window_s) / geo.DT
    for peak, rest in (("force_peak_n", "force_rest_n"), ("torque_peak_nm", "torque_rest_nm")):
        bound = (1 - g) ** k * (conv[peak] + conv[rest].abs()) + 2 * F32 * conv[rest].abs()
        assert ((imp[rest] - conv[rest]).abs() <= bound).all(), rest
    assert cli.main(["robot-log", "validate", str(log)]) == 0


def test_projection_of_another_plane(tmp_path, recording, converted):
    """The plane's x along world -y, its height along world x, the origin moved."""
    cfg = rb.BagConfig(plane_x_axis="-y", plane_height_axis="x", origin_m=(0.5, 0.2, 0.8),
                       pose_topic="/tool", wrench_topic="/ft", record_topic="/actions")
    rbe.write_bag(tmp_path / "b.bag", rbe.bag_messages(recording, cfg))
    imp = rb.import_bag(tmp_path / "b.bag", cfg)
    for c, scale in (("x_m", 1.0), ("y_m", 1.0), ("theta_rad", math.pi)):
        np.testing.assert_allclose(imp[c], converted[c], rtol=0, atol=16 * F64 * scale)
    rbe.write_bag(tmp_path / "default.bag", rbe.bag_messages(recording, rb.BagConfig()))
    default = rb.import_bag(tmp_path / "default.bag")
    for c in ("force_peak_n", "torque_peak_nm", "force_rest_n", "torque_rest_nm"):
        np.testing.assert_allclose(imp[c], default[c], rtol=4 * F64, atol=0, err_msg=c)
    # read with the default axes the same bag is another plane
    with pytest.raises(schema.RobotLogError, match="no topic '/pose'"):
        rb.import_bag(tmp_path / "b.bag")


def test_transform_stamped_poses(tmp_path, recording, converted):
    cfg = rb.BagConfig()
    store = _types()
    msgs = []
    for ns, topic, msg in rbe.bag_messages(recording, cfg):
        if topic == cfg.pose_topic:
            p = msg.pose
            msg = store["geometry_msgs/msg/TransformStamped"](
                header=msg.header, child_frame_id="tool", transform=store[
                    "geometry_msgs/msg/Transform"](translation=store[
                        "geometry_msgs/msg/Vector3"](x=p.position.x, y=p.position.y,
                                                     z=p.position.z), rotation=p.orientation))
        msgs.append((ns, topic, msg))
    rbe.write_bag(tmp_path / "tf.bag", msgs)
    imp = rb.import_bag(tmp_path / "tf.bag")
    np.testing.assert_allclose(imp["x_m"], converted["x_m"], rtol=0, atol=16 * F64 * 0.1)


# ---- bad bags: one line naming the bag, the topic and the stamp; exit 2; nothing written ------
def _types():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE).types


def _import_error(capsys, bag: Path, out: Path, *sets: str) -> str:
    args = ["robot-log", "import", str(bag), "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("pegexplore robot-log: error: ")
    assert not out.exists() and not list(out.parent.glob(f".{out.name}*"))
    return err


def _tampered(recording, topic: str, change) -> list:
    cfg = rb.BagConfig()
    msgs = rbe.bag_messages(recording, cfg)
    name = {"pose": cfg.pose_topic, "wrench": cfg.wrench_topic, "record": cfg.record_topic}[topic]
    return change([m for m in msgs if m[1] == name], [m for m in msgs if m[1] != name])


@pytest.mark.parametrize("suffix", [".bag", ""])
def test_missing_topic(tmp_path, capsys, recording, suffix):
    bag = tmp_path / f"b{suffix}"
    rbe.write_bag(bag, _tampered(recording, "record", lambda mine, rest: rest))
    err = _import_error(capsys, bag, tmp_path / "log.csv")
    assert f"{bag}: no topic '/exploration/action' (the bag has: /pose, /wrench)" in err


def test_unknown_message_type(tmp_path, capsys, recording):
    f64 = _types()["std_msgs/msg/Float64"]
    bag = tmp_path / "b.bag"
    rbe.write_bag(bag, _tampered(recording, "pose", lambda mine, rest: sorted(
        rest + [(ns, t, f64(data=1.0)) for ns, t, _ in mine], key=lambda m: m[0])))
    err = _import_error(capsys, bag, tmp_path / "log.csv")
    assert ("topic '/pose' has message type 'std_msgs/msg/Float64', which cannot be read as "
            "geometry_msgs/msg/PoseStamped or geometry_msgs/msg/TransformStamped") in err


def test_unsorted_stamps(tmp_path, capsys, recording):
    def swap(mine, rest):  # two wrench messages' header stamps exchanged (bag times sorted)
        a, b = mine[10], mine[11]
        mine[10] = (a[0], a[1], dataclasses.replace(a[2], header=b[2].header))
        mine[11] = (b[0], b[1], dataclasses.replace(b[2], header=a[2].header))
        return sorted(mine + rest, key=lambda m: m[0])

    bag = tmp_path / "b.bag"
    rbe.write_bag(bag, _tampered(recording, "wrench", swap))
    err = _import_error(capsys, bag, tmp_path / "log.csv")
    t10 = (rbe.START_S * 10**9 + 10 * rbe.WRENCH_EVERY * 10**6) * 1e-9
    assert (f"topic '/wrench': stamps are not sorted: message 11 at {t10:.6f} s is not after "
            f"{t10 + 0.002:.6f} s") in err


def test_gap(tmp_path, capsys, recording):
    bag = tmp_path / "b.bag"
    rbe.write_bag(bag, _tampered(recording, "wrench", lambda mine, rest: sorted(
        mine[:100] + mine[200:] + rest, key=lambda m: m[0])))
    err = _import_error(capsys, bag, tmp_path / "log.csv")
    t99 = (rbe.START_S * 10**9 + 99 * rbe.WRENCH_EVERY * 10**6) * 1e-9
    assert f"topic '/wrench': gap of 0.202 s after {t99:.6f} s (max_gap_s = 0.1)" in err
    # with a larger allowed gap, the action whose window lies in the gap is named
    err = _import_error(capsys, bag, tmp_path / "log.csv", "max_gap_s=0.5")
    assert "no wrench message in its window (since the previous record)" in err


@pytest.mark.parametrize(("text", "problem"), [
    ('{"episode": 0}', " has no field 'action'"),
    ('{"episode": 0, "action": [0, 0, 0], "phase": "steer", "aborted": false, '
     '"success": false, "step": "x"}', ": field 'step' = 'x' is not a JSON int"),
    ('{"episode": 0, "action": [0, 0], "phase": "steer", "aborted": false, "success": false}',
     ": field 'action' = [0, 0] is not 3 numbers"),
    ("episode 0", " is not JSON: "),
    ("[1]", " is not a JSON object"),
])
def test_bad_record(tmp_path, capsys, recording, text, problem):
    string = _types()["std_msgs/msg/String"]
    bag = tmp_path / "b.bag"
    rbe.write_bag(bag, _tampered(recording, "record", lambda mine, rest: sorted(
        [*rest, (mine[0][0], mine[0][1], string(data=text)), *mine[1:]],
        key=lambda m: m[0])))
    err = _import_error(capsys, bag, tmp_path / "log.csv")
    first = (rbe.START_S * 10**9 + recording.ends[0] * 10**6) * 1e-9
    assert f"record at {first:.6f} s{problem}" in err


@pytest.mark.parametrize("kind", ["ros1", "sqlite3", "mcap"])
def test_truncated_bag(tmp_path, capsys, recording, kind):
    bag = tmp_path / _bag_name(kind)
    rbe.write_bag(bag, rbe.bag_messages(recording, rb.BagConfig()), storage=kind.replace(
        "ros1", "sqlite3"))
    data = bag if kind == "ros1" else next(p for p in bag.iterdir() if p.name != "metadata.yaml")
    data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    err = _import_error(capsys, bag, tmp_path / "log.csv")
    assert f"{bag}: cannot read the bag (truncated or corrupt?): " in err


def test_not_a_bag(tmp_path, capsys):
    (tmp_path / "folder").mkdir()
    err = _import_error(capsys, tmp_path / "folder", tmp_path / "log.csv")
    assert "a folder without metadata.yaml is not a ROS 2 bag" in err
    err = _import_error(capsys, tmp_path / "none.bag", tmp_path / "log.csv")
    assert "none.bag: not found" in err


def test_config_checks(tmp_path, capsys):
    for sets, msg in ((["plane_height_axis=\"-x\""], "plane_height_axis"),
                      (["force_threshold_n=4.0"], "both or neither"),
                      (["origin_m=[1.0]"], "origin_m")):
        assert msg in _import_error(capsys, EXAMPLE, tmp_path / "log.csv", *sets)


def test_thresholds_are_logged_and_checked(tmp_path, recording):
    cfg = rb.BagConfig(force_threshold_n=4.365, torque_threshold_nm=0.05067)  # the run's guard
    # the first two episodes (no abort; the insertion's peaks are within the thresholds)
    bag = tmp_path / "b.bag"
    rbe.write_bag(bag, _tampered(recording, "record", lambda mine, rest: sorted(
        rest + [m for m in mine if '"episode": 2' not in m[2].data], key=lambda m: m[0])))
    df = rb.import_bag(bag, cfg)
    assert set(df["force_threshold_n"]) == {4.365} and not df["aborted"].any()
    # thresholds that no logged reading reaches contradict the aborts of episode 2
    rbe.write_bag(tmp_path / "all.bag", rbe.bag_messages(recording, rb.BagConfig()))
    with pytest.raises(schema.RobotLogError, match=r"is aborted but its peak reading .* within the "
                       r"thresholds \(100 N, 100 N m\): with the thresholds given, the wrench"):
        rb.import_bag(tmp_path / "all.bag", cfg.replace(force_threshold_n=100.0,
                                                         torque_threshold_nm=100.0))


# ---- the committed example bag and the notebook's library path -------------------------------
def test_example_bag_is_analysed_as_robot(tmp_path):
    from pegexplore.experiments.robot import robot_log, robot_summary

    assert EXAMPLE.is_file() and EXAMPLE.stat().st_size < 2_000_000
    wb = types.SimpleNamespace(paths=types.SimpleNamespace(data=tmp_path))
    log, source = robot_log(wb, str(EXAMPLE))  # type: ignore[arg-type]
    assert source == "robot" and set(log["source"]) == {"robot"}
    summary = robot_summary(wb, log, source)  # type: ignore[arg-type]
    assert summary["source"] == "robot" and summary["steps"] == len(log) > 0
    assert (tmp_path / "robot_log_summary.json").is_file()
