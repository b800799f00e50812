"""Loading valid specs: normalization to SI tuples, defaults, and source locations."""

from __future__ import annotations

import math

import pytest
from spec_fixtures import SPECS_DIR

from taskdsl.errors import Location, SpecError
from taskdsl.spec import (
    ControllerSpec,
    LimitsSpec,
    RobotSpec,
    Spec,
    TaskSpec,
    check_spec,
    load_spec,
    loads_spec,
)


def test_table2_point_to_point_matches_the_paper():
    spec = load_spec(SPECS_DIR / "table2_point_to_point.yaml")
    assert spec.name == "table2_point_to_point"
    assert spec.robot == RobotSpec(builtin="lwr4")
    assert spec.controller == ControllerSpec(rate=500.0, stiffness=(200.0,), regularization=0.01, strategy="cascade")
    deg = math.pi / 180
    lower, upper = spec.limits.position
    assert lower == pytest.approx((-120 * deg,)) and upper == pytest.approx((120 * deg,))
    assert spec.limits.velocity == pytest.approx((20 * deg,))
    assert spec.limits.acceleration == pytest.approx((1000 * deg,))
    assert spec.limits.torque == (15.0,)
    force, orientation, reach, posture = spec.tasks
    assert (force.type, force.frame, force.subspace, force.min, force.max, force.gain, force.priority) == (
        "wrench",
        "tool",
        ("fx",),
        (5.0,),
        (10.0,),
        100.0,
        1,
    )
    assert orientation.target == "initial" and orientation.min is None and orientation.priority == 2
    assert reach.target == (0.8, 0.0, 0.3) and reach.gain == 3.0
    assert posture.target == (0.0,) and posture.gain == 0.3 and posture.frame is None


def test_table3_cup_holding_has_a_box_range_and_a_disturbance():
    spec = load_spec(SPECS_DIR / "table3_cup_holding.yaml")
    box = spec.tasks[1]
    assert (box.min, box.max, box.target) == ((0.2, 0.2, 0.4), (0.5, 0.5, 0.7), None)
    assert box.bounds() == ((0.2, 0.2, 0.4), (0.5, 0.5, 0.7))
    assert spec.tasks[2].type == "joint_torque"
    (push,) = spec.scene.disturbances
    assert push.body == "link7" and push.start < push.end


def test_decoupled_spec_selects_y_and_z():
    spec = load_spec(SPECS_DIR / "fig5_rho0_decoupled.yaml")
    reach = spec.tasks[2]
    assert reach.subspace == ("y", "z") and reach.dimension == 2
    assert spec.controller.regularization == 0.0


def test_defaults_fill_missing_sections(minimal_text):
    spec = loads_spec(minimal_text)
    assert spec.robot == RobotSpec() and spec.controller == ControllerSpec() and spec.limits == LimitsSpec()
    assert spec.scene is None and spec.source is None
    assert spec.tasks == (TaskSpec(name="posture", type="joint_position", target=(0.0,)),)


def test_target_sets_both_bounds_only_through_the_helper():
    task = loads_spec(
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: position, frame: tool, target: [1, 2, 3]}\n"
    ).tasks[0]
    assert task.min is None and task.max is None  # the source is kept as written
    assert task.bounds() == ((1.0, 2.0, 3.0), (1.0, 2.0, 3.0))


def test_locations_of_every_key_are_kept():
    text = (
        "taskdsl: 1\n"
        "name: t\n"
        "tasks:\n"
        "  - name: reach\n"
        "    type: position\n"
        "    frame: tool0\n"
        "    subspace: [y, z]\n"
        "    target: [0.8, 0.0, 0.3]\n"
    )
    task = loads_spec(text, "reach.yaml").tasks[0]
    assert task.loc == Location("reach.yaml", 4, 5)
    assert task.where("frame") == Location("reach.yaml", 6, 12)
    assert task.where("target") == Location("reach.yaml", 8, 13)
    assert task.field_locs["subspace[1]"] == Location("reach.yaml", 7, 19)
    assert task.where("gain") == task.loc  # not given: falls back to the task


def test_one_sided_ranges_and_units_per_row():
    text = (
        "taskdsl: 1\nname: t\ntasks:\n"
        "  - {name: low, type: joint_position, min: -90 deg}\n"
        "  - {name: lift, type: pose, frame: tool, target: [10 cm, 0, 0.5 m, 0, 90 deg, 0]}\n"
        "  - {name: push, type: wrench, frame: tool, subspace: [fz, tz], max: [20 N, 1 Nm]}\n"
    )
    low, lift, push = loads_spec(text).tasks
    assert low.min == pytest.approx((-math.pi / 2,)) and low.max is None
    assert lift.target == pytest.approx((0.1, 0.0, 0.5, 0.0, math.pi / 2, 0.0))
    assert push.max == (20.0, 1.0)


def test_explicit_orthonormal_subspace_and_gain_matrix():
    text = (
        "taskdsl: 1\nname: t\ntasks:\n"
        "  - name: diagonal\n    type: position\n    frame: tool\n"
        "    subspace: [[0.7071067811865476, 0.7071067811865476, 0], [0, 0, 1]]\n"
        "    target: [0.5, 0.3]\n"
        "    gain: [[2, 0], [0, 3]]\n"
    )
    task = loads_spec(text).tasks[0]
    assert task.subspace_is_matrix and task.dimension == 2
    assert task.gain == ((2.0, 0.0), (0.0, 3.0))


def test_joint_tasks_accept_any_joint_names():
    text = (
        "taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, subspace: [joint2, elbow], target: [0, 1]}\n"
    )
    assert loads_spec(text).tasks[0].subspace == ("joint2", "elbow")


def test_urdf_robot_relative_to_the_spec_file(tmp_path):
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "arm.urdf").write_text("<robot name='arm'/>")
    path = tmp_path / "spec.yaml"
    path.write_text(
        "taskdsl: 1\nname: t\nrobot: {urdf: robots/arm.urdf}\ntasks:\n  - {name: a, type: joint_position, target: 0}\n"
    )
    spec = load_spec(path)
    assert spec.robot == RobotSpec(builtin=None, urdf="robots/arm.urdf")
    assert spec.base_dir == str(tmp_path)


def test_expression_task_keeps_its_formula():
    text = (
        "taskdsl: 1\nname: t\ntasks:\n"
        '  - {name: h, type: expression, expr: "position(tool).z - position(link4).z", min: 0.1}\n'
    )
    task = loads_spec(text).tasks[0]
    assert task.expr == "position(tool).z - position(link4).z" and task.min == (0.1,)


def test_shared_priority_with_weights():
    text = (
        "taskdsl: 1\nname: t\ntasks:\n"
        "  - {name: a, type: joint_position, target: 0, priority: 2, weight: 0.5}\n"
        "  - {name: b, type: joint_torque, target: 0, priority: 2}\n"
    )
    a, b = loads_spec(text).tasks
    assert (a.priority, a.weight, b.priority, b.weight) == (2, 0.5, 2, 1.0)


def test_utf8_bom_and_bytes_are_accepted(minimal_text):
    assert loads_spec(b"\xef\xbb\xbf" + minimal_text.encode()).name == "minimal"


def test_python_built_specs_get_the_same_checks():
    check_spec(Spec(name="ok", tasks=(TaskSpec("a", "joint_position", target=0),)))
    bad = Spec(name="bad", tasks=(TaskSpec("a", "position", min=(0, 0, 1), max=(1, 1, 0)),))
    with pytest.raises(SpecError) as caught:
        check_spec(bad)
    messages = [d.message for d in caught.value.diagnostics]
    assert any("needs 'frame'" in m for m in messages) and any("min (1) > max (0)" in m for m in messages)
