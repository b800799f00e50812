"""Property test: randomly generated specs survive dump_spec -> loads_spec unchanged."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from taskdsl.spec import ControllerSpec, SceneSpec, Spec, TaskSpec, dump_spec, loads_spec

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
non_negative = st.floats(min_value=0, max_value=1e6, allow_nan=False)
gain_value = st.floats(min_value=0, max_value=2.0, allow_nan=False)  # at most 2 x the lowest rate drawn (1 Hz)
ROWS = {"position": 3, "orientation": 3, "pose": 6, "wrench": 6}


@st.composite
def tasks(draw, index: int) -> TaskSpec:
    task_type = draw(st.sampled_from(["joint_position", "joint_torque", *ROWS]))
    rows = ROWS.get(task_type)
    bound = draw(st.sampled_from(["target", "min", "max", "initial"]))
    whole = bound == "target" and task_type in ("orientation", "pose")  # a rotation target is whole
    size = rows if whole else (draw(st.sampled_from([1, rows])) if rows else draw(st.integers(1, 7)))
    values = tuple(draw(st.lists(finite, min_size=size, max_size=size)))
    gain = draw(st.one_of(gain_value, st.lists(gain_value, min_size=1, max_size=1).map(tuple)))
    return TaskSpec(
        name=f"task{index}",
        type=task_type,
        priority=draw(st.integers(1, 5)),
        frame="tool" if rows else None,
        target="initial" if bound == "initial" else (values if bound == "target" else None),
        min=values if bound == "min" else None,
        max=values if bound == "max" else None,
        gain=gain,
        weight=draw(st.floats(min_value=1e-6, max_value=1e6)),
    )


@st.composite
def specs(draw) -> Spec:
    count = draw(st.integers(1, 4))
    return Spec(
        name="generated",
        tasks=tuple(draw(tasks(index)) for index in range(count)),
        controller=ControllerSpec(rate=draw(st.floats(1, 1e4)), regularization=draw(non_negative)),
        scene=draw(
            st.none()
            | st.builds(
                SceneSpec, initial=st.lists(finite, min_size=1, max_size=7).map(tuple), duration=st.floats(1e-3, 1e3)
            )
        ),
    )


@settings(max_examples=60, deadline=None)
@given(specs())
def test_generated_specs_round_trip(spec):
    assert loads_spec(dump_spec(spec)) == spec
