"""The live session without a browser: parameters at the next control step, push, swap, controls."""

from __future__ import annotations

import time

import numpy as np
import pytest

from taskdsl.studio.controls import parameter_controls
from taskdsl.studio.session import PUSH_SECONDS

from .conftest import make_studio


@pytest.fixture(scope="module")
def paused(tmp_path_factory):
    studio = make_studio(tmp_path_factory.mktemp("session"), paused=True)
    studio.session.start()
    yield studio
    studio.session.close()


def test_a_parameter_takes_effect_at_the_next_control_step(paused):
    session = paused.session
    session.step_once().wait(5)
    before = session.latest().data
    session.set_parameter("reach.target", 1, 0.3).wait(5)
    assert session.latest().data["step"] == before["step"]  # nothing ran
    session.step_once().wait(5)
    after = session.latest().data
    assert after["step"] == before["step"] + 1
    assert after["tasks"]["reach"][1][1] == 0.3 and after["tasks"]["reach"][2][1] == 0.3  # min and max, from C
    assert before["tasks"]["reach"][1][1] == 0.0


def test_gain_diagonal_and_bad_names(paused):
    session = paused.session
    session.set_parameter("posture.gain", None, 0.7).wait(5)
    assert np.array_equal(session._run.controller.parameter("posture.gain"), np.eye(7) * 0.7)
    session.set_parameter("posture.gain", 2, 0.9).wait(5)
    assert session._run.controller.parameter("posture.gain")[2, 2] == 0.9
    with pytest.raises(KeyError, match="available: controller.regularization"):
        session.set_parameter("reach.nope", 0, 1.0)
    with pytest.raises(ValueError, match="finite"):
        session.set_parameter("reach.min", 0, float("nan"))


def test_push_applies_a_force_for_its_duration(paused):
    session = paused.session
    arm = session._run.arm
    session.push().wait(5)
    session.step_once().wait(5)
    body = np.flatnonzero(np.abs(arm.data.xfrc_applied).sum(axis=1))
    assert body.size == 1 and session.latest().data["pushing"]
    steps = int(PUSH_SECONDS / session._run.controller.period) + 1
    for _ in range(steps):
        session.step_once()
    session.step_once().wait(10)
    assert not np.abs(arm.data.xfrc_applied).any() and not session.latest().data["pushing"]


def test_swap_goes_on_from_the_arm_s_state(paused):
    studio = paused
    session = studio.session
    text = studio.editor.read().replace("gain: 0.3", "gain: 0.4")
    checked = studio.editor.check(text)
    assert checked.spec is not None
    controller = studio.editor.build(checked.spec, text)
    assert studio.editor.build(checked.spec, text) is controller  # cached by the text
    session.step_once().wait(5)
    t, q = session.latest().data["t"], session.latest().data["q"]
    session.swap(checked.spec, controller).wait(5)
    assert session.swap_error is None and session._run.controller is controller
    assert session.latest().data["t"] == t and session.latest().data["q"] == q
    session.step_once().wait(5)
    assert session.latest().data["t"] > t and session.swaps == 1


def test_controls_carry_units_and_ranges(paused):
    controller = paused.session._run.controller
    controls = {c["name"]: c for c in parameter_controls(controller.manifest, controller.params)}
    assert controls["contact_force.min"]["unit"] == "N" and controls["contact_force.min"]["elements"][0]["value"] == 5
    assert controls["reach.target"]["unit"] == "m" and controls["reach.target"]["kind"] == "target"
    assert controls["keep_orientation.min"]["unit"] == "rad"
    assert controls["posture.gain"]["kind"] == "diagonal" and controls["posture.gain"]["unit"] == "1/s"
    assert controls["limits.velocity"]["unit"] == "rad/s" and controls["controller.stiffness"]["unit"] == "Nm/rad"
    assert controls["keep_orientation.reference"]["kind"] == "matrix"
    for c in controls.values():
        for e in c["elements"]:
            assert not e["tunable"] or e["min"] <= e["value"] <= e["max"], (c["name"], e)


def test_running_session_keeps_real_time(tmp_path):
    studio = make_studio(tmp_path)
    studio.session.start()
    try:
        time.sleep(1.0)
        stats = studio.session.stats.as_dict()
    finally:
        studio.session.close()
    # Paced to the wall clock: never ahead of it by more than a chunk.
    assert stats["sim_seconds"] > 0.2 and stats["realtime_factor"] < 1.1
