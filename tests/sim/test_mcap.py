"""MCAP export of a simulation (taskdsl.sim.mcap_log): ROS 2 schemas, read back with mcap-ros2-support."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from taskdsl import pipeline
from taskdsl.cli import main
from taskdsl.model import load_robot
from taskdsl.sim.run import simulate

pytest.importorskip("mcap_ros2")
from mcap.reader import make_reader  # noqa: E402  (after the skip)
from mcap_ros2.decoder import DecoderFactory  # noqa: E402

from taskdsl.sim.mcap_log import write_mcap, write_sim_mcap  # noqa: E402

SPECS = Path(__file__).resolve().parents[2] / "specs"
TABLE2 = SPECS / "table2_point_to_point.yaml"


def read_back(path: Path) -> tuple[dict[str, list], dict[str, str], str]:
    """topic -> [(log_time_ns, message)], topic -> schema name, and the file's profile."""
    topics: dict[str, list] = {}
    schemas: dict[str, str] = {}
    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        profile = reader.get_header().profile
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            topics.setdefault(channel.topic, []).append((message.log_time, decoded))
            schemas[channel.topic] = schema.name
    return topics, schemas, profile


@pytest.fixture(scope="module")
def table2_log(tmp_path_factory):
    spec = pipeline.load(TABLE2)
    controller = pipeline.compile(spec, tmp_path_factory.mktemp("mcap") / "controller")
    return simulate(spec, controller, load_robot(spec.robot, spec.base_dir), duration=0.4, progress=False).log


def test_a_simulation_reads_back_with_ros2_schemas(table2_log, tmp_path):
    log = table2_log
    path = write_sim_mcap(log, tmp_path / "log.mcap")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.mcap"]  # no temporary file left
    topics, schemas, profile = read_back(path)
    assert profile == "ros2"
    assert schemas["/joint_states"] == schemas["/joint_command"] == "sensor_msgs/msg/JointState"
    assert schemas["/tool_wrench"] == "geometry_msgs/msg/WrenchStamped"
    assert schemas["/tasks/contact_force/value"] == "std_msgs/msg/Float64MultiArray"
    expected_topics = {"/joint_states", "/joint_command", "/tool_wrench"}
    expected_topics |= {f"/tasks/{name}/{part}" for name in log.task_names for part in ("value", "lower", "upper")}
    assert set(topics) == expected_topics
    steps = len(log)
    assert all(len(messages) == steps for messages in topics.values())

    states = topics["/joint_states"]
    np.testing.assert_array_equal([m.position for _, m in states], log["q"])
    np.testing.assert_array_equal([m.velocity for _, m in states], log["qdot"])
    np.testing.assert_array_equal([m.effort for _, m in states], log["tau"])
    assert list(states[0][1].name) == log.meta["joint_names"]
    commands = topics["/joint_command"]
    np.testing.assert_array_equal([m.position for _, m in commands], log["q_v"])
    np.testing.assert_array_equal([m.velocity for _, m in commands], log["qdot_v"])
    # Stamps and log times are the log's time, in ns.
    times = np.array([t for t, _ in states]) * 1e-9
    np.testing.assert_allclose(times, log.t, atol=1e-9)
    stamp = states[-1][1].header.stamp
    assert stamp.sec + stamp.nanosec * 1e-9 == pytest.approx(log.t[-1], abs=1e-9)

    wrench = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z] for _, m in topics["/tool_wrench"]])
    np.testing.assert_array_equal(wrench, log["wrench_measured"][:, :3])
    for name in log.task_names:
        value, lower, upper = log.task(name)
        np.testing.assert_array_equal([m.data for _, m in topics[f"/tasks/{name}/value"]], value)
        np.testing.assert_array_equal([m.data for _, m in topics[f"/tasks/{name}/lower"]], lower)
        np.testing.assert_array_equal([m.data for _, m in topics[f"/tasks/{name}/upper"]], upper)
    label = topics["/tasks/reach/value"][0][1].layout.dim[0].label
    assert label == "x,y,z"


def test_rows_without_a_wrench_are_left_out(tmp_path):
    t = np.arange(3) * 0.002
    q = np.zeros((3, 2))
    wrench = np.array([[1.0, 2, 3, 4, 5, 6], [np.nan] * 6, [7.0, 8, 9, 10, 11, 12]])
    write_mcap(tmp_path / "x.mcap", t=t, joint_names=["a", "b"], q=q, qdot=q, tau=q, q_v=q, wrench=wrench)
    topics, _, _ = read_back(tmp_path / "x.mcap")
    assert [m.wrench.torque.z for _, m in topics["/tool_wrench"]] == [6.0, 12.0]
    assert [list(m.velocity) for _, m in topics["/joint_command"]] == [[], [], []]  # no qdot_v given


def test_sim_mcap_without_the_packages_says_how_to_install(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "mcap_ros2.writer", None)  # import fails as if not installed
    out = tmp_path / "run"
    status = main(["sim", str(TABLE2), "--duration", "0.1", "--out", str(out), "--mcap", "--no-progress"])
    assert status == 3
    err = capsys.readouterr().err
    assert "pip install 'taskdsl[mcap]'" in err and "Traceback" not in err
    assert not out.exists()  # refused before anything was written


def test_sim_command_writes_log_mcap(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["sim", str(TABLE2), "--duration", "0.1", "--out", str(out), "--mcap", "--no-progress"]) == 0
    assert str(out / "log.mcap") in capsys.readouterr().out
    topics, _, _ = read_back(out / "log.mcap")
    assert len(topics["/joint_states"]) == 50
