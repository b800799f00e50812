"""Everything that crosses from Python into C is checked: shape and real numbers (issue 12.10).

Before, ``reset([x])`` made the C read 7 doubles from a 1-element buffer, ``initial_parameters``
wrote past a short one, and ``step(q=0.5)``, ``params = 0.0`` or complex, bool and string
values were broadcast or cast silently. Each is now a ValueError naming the expected shape,
and nothing of the controller's state changes.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import SPECS

TABLE2 = SPECS / "table2_point_to_point.yaml"


@pytest.fixture
def controller(compiled):
    controller, _ = compiled(TABLE2)
    controller.params = controller.default_parameters()
    controller.reset(np.full(controller.n, 0.3))
    return controller


def state(controller) -> tuple[np.ndarray, np.ndarray]:
    return controller.params.copy(), controller.qdot_prev


def assert_unchanged(controller, before) -> None:
    np.testing.assert_array_equal(controller.params, before[0])
    np.testing.assert_array_equal(controller.qdot_prev, before[1])


WRONG_VECTORS = {
    "one_element": [0.5],
    "scalar": 0.5,
    "too_long": np.zeros(8),
    "column": np.zeros((7, 1)),
    "empty": [],
}
NOT_REAL = {
    "strings": ["0.1"] * 7,
    "bools": [True] * 7,
    "bool_array": np.ones(7, dtype=bool),
    "mixed_bool": [0.1, True, 0.0, 0.0, 0.0, 0.0, 0.0],
    "complex": np.zeros(7, dtype=complex),
    "objects": np.array([0.1] * 6 + [None], dtype=object),
    "ragged": [[0.1, 0.2], [0.3]],
}


def feed(controller, where: str, value) -> None:
    """Hand ``value`` to the controller as the joint vector ``where`` names."""
    good = np.full(controller.n, 0.3)
    if where == "q":
        controller.step(value, good)
    elif where == "q_v":
        controller.step(good, value)
    elif where == "qdot_prev":
        controller.qdot_prev = value
    elif where == "reset":
        controller.reset(value)
    else:
        controller.initial_parameters(value)


@pytest.mark.parametrize("value", list(WRONG_VECTORS.values()), ids=list(WRONG_VECTORS))
@pytest.mark.parametrize("where", ["q", "q_v", "qdot_prev", "reset", "initial_parameters"])
def test_joint_vectors_of_another_shape_are_refused(controller, where, value):
    before = state(controller)
    with pytest.raises(ValueError, match=r"shape \(7,\)"):
        feed(controller, where, value)
    assert_unchanged(controller, before)


@pytest.mark.parametrize("value", list(NOT_REAL.values()), ids=list(NOT_REAL))
@pytest.mark.parametrize("where", ["q", "q_v", "qdot_prev", "reset"])
def test_values_that_are_not_real_numbers_are_refused(controller, where, value):
    before = state(controller)
    with pytest.raises(ValueError, match=r"real numbers of shape \(7,\)"):
        feed(controller, where, value)
    assert_unchanged(controller, before)


@pytest.mark.parametrize(
    "value", [0.0, np.zeros(3), "params", np.zeros(1000)], ids=["scalar", "short", "string", "long"]
)
@pytest.mark.parametrize("where", ["setter", "step", "initial_parameters"])
def test_parameter_vectors_of_another_shape_are_refused(controller, where, value):
    before = state(controller)
    size = controller.params.size
    with pytest.raises(ValueError, match=rf"params must be .*shape \({size},\)"):
        if where == "setter":
            controller.params = value
        elif where == "step":
            controller.step(np.full(controller.n, 0.3), np.full(controller.n, 0.3), value)
        else:
            controller.initial_parameters(np.full(controller.n, 0.3), value)
    assert_unchanged(controller, before)


def test_initial_parameters_never_writes_past_a_short_buffer(controller):
    with pytest.raises(ValueError, match=r"shape"):
        controller.initial_parameters(np.zeros(controller.n), np.zeros(10))


def test_set_parameter_refuses_other_shapes_and_non_numbers(controller):
    before = state(controller)
    with pytest.raises(ValueError, match=r"reach\.min.*\(3, 1\)"):
        controller.set_parameter("reach.min", [0.1, 0.2])
    with pytest.raises(ValueError, match=r"real numbers"):
        controller.set_parameter("reach.min", ["a", "b", "c"])
    with pytest.raises(ValueError, match=r"real numbers"):
        controller.set_parameter("reach.min", [1j, 0, 0])
    with pytest.raises(ValueError, match=r"real numbers"):
        controller.set_parameter("limits.velocity", True)
    assert_unchanged(controller, before)
    controller.set_parameter("limits.velocity", 0.5)  # a scalar fills the block, as documented
    assert np.all(controller.parameter("limits.velocity") == 0.5)


def test_well_formed_inputs_of_any_real_type_give_the_same_step(controller):
    """Lists, tuples, int arrays and float32 arrays are real numbers of the right shape.

    (The same q every step: the cascade then warm-starts, which moves the result by ~1e-13.)
    """
    q = np.array([0, 1, 0, -1, 0, 1, 0])
    controller.qdot_prev = np.zeros(controller.n)
    expected = controller.step(q.astype(float), q.astype(float)).raw[0].copy()
    for form in (q.tolist(), tuple(q.tolist()), q, q.astype(np.float32), q.astype(float).tolist()):
        controller.qdot_prev = [0.0] * controller.n
        np.testing.assert_allclose(controller.step(form, form).raw[0], expected, rtol=0, atol=1e-9)
    params = controller.params.tolist()
    controller.params = params
    controller.qdot_prev = np.zeros(controller.n)
    np.testing.assert_allclose(controller.step(q, q, params).raw[0], expected, rtol=0, atol=1e-9)
    with pytest.raises(ValueError, match=r"params"):
        controller.params = None


def test_an_unknown_parameter_name_lists_the_available_ones(controller):
    for call in (lambda: controller.parameter("reach.mni"), lambda: controller.set_parameter("reach.mni", 0.1)):
        with pytest.raises(KeyError, match=r"unknown parameter 'reach\.mni'; available: .*reach\.min"):
            call()


def test_time_steps_runs_the_same_step_as_step_and_times_each_row(controller):
    """The timed replay (Controller.time_steps) calls the step ``step`` calls: the same
    outputs for the same inputs, in order, one positive time per row."""
    rng = np.random.default_rng(3)
    q = 0.3 + 0.05 * rng.standard_normal((5, controller.n))
    q_v = q + 0.01 * rng.standard_normal((5, controller.n))
    start = np.full(controller.n, 0.3)
    controller.reset(start)
    stepped = [controller.step(q[k], q_v[k]).raw[0].copy() for k in range(len(q))]
    qdot_prev = np.vstack([np.zeros((1, controller.n)), [s[: controller.n] for s in stepped[:-1]]])
    controller.reset(start)
    times = controller.time_steps(q, q_v, qdot_prev)
    assert times.shape == (5,) and np.all(times > 0)
    np.testing.assert_array_equal(controller.last_result().raw[0], stepped[-1])
    np.testing.assert_array_equal(controller.qdot_prev, stepped[-1][: controller.n])
    params = np.tile(controller.params, (5, 1))
    controller.reset(start)
    controller.time_steps(q, q_v, params=params)  # qdot_prev carried from call to call, as in a run
    np.testing.assert_array_equal(controller.last_result().raw[0], stepped[-1])


def test_time_steps_refuses_rows_of_another_shape(controller):
    good = np.full((3, controller.n), 0.3)
    before = state(controller)
    for q, q_v, qdot_prev, params in (
        (good[:, :3], good, None, None),
        (good, good[:2], None, None),
        (good, good, good[:, :1], None),
        (good, good, None, np.zeros((3, 2))),
        (0.3, good, None, None),
    ):
        with pytest.raises(ValueError, match=r"shape"):
            controller.time_steps(q, q_v, qdot_prev, params)
    assert_unchanged(controller, before)
