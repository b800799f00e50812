"""One Controller, one thread at a time (issue 12.11); a Controller per thread shares nothing.

Before, two threads stepping one Controller corrupted 19 897 of 20 000 results without a
word and then the workspace (a double free). A call that overlaps another now raises
ConcurrentUseError and writes nothing; every step that ran returns its own, correct result.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

from taskdsl.errors import ConcurrentUseError
from taskdsl.runtime import Controller
from tests.conftest import SPECS

TABLE2 = SPECS / "table2_point_to_point.yaml"
STEPS = 3000  # steps per thread (bounded)


def two_states(n: int):
    """Two states far apart (each step of one after the other starts cold)."""
    a = np.linspace(-0.4, 0.4, n)
    return (a, a + 0.01), (-a, -a - 0.01)


def fresh(controller) -> None:
    controller.params = controller.default_parameters()
    controller.set_parameter("limits.acceleration", 1e7)  # the result then does not depend on qdot_prev
    controller.qdot_prev = np.zeros(controller.n)


def test_a_call_while_another_thread_is_inside_one_raises(compiled):
    controller, _ = compiled(TABLE2)
    fresh(controller)
    q = np.zeros(controller.n)
    before = controller.params.copy(), controller.qdot_prev
    inside, leave = threading.Event(), threading.Event()

    def hold():  # stands for a thread in the middle of a call: it holds the controller's lock
        with controller._exclusive():
            inside.set()
            leave.wait(10)

    holder = threading.Thread(target=hold)
    holder.start()
    try:
        assert inside.wait(10)
        for call in (
            lambda: controller.step(q, q),
            lambda: controller.reset(q),
            lambda: setattr(controller, "params", before[0]),
            lambda: setattr(controller, "qdot_prev", q),
            lambda: controller.set_parameter("limits.velocity", 1.0),
        ):
            with pytest.raises(ConcurrentUseError, match="one thread at a time"):
                call()
    finally:
        leave.set()
        holder.join()
    np.testing.assert_array_equal(controller.params, before[0])
    np.testing.assert_array_equal(controller.qdot_prev, before[1])
    assert controller.step(q, q).status == 0  # free again


def test_two_threads_on_one_controller_get_refusals_never_wrong_results(compiled):
    controller, _ = compiled(TABLE2)
    fresh(controller)
    reference = Controller(controller.folder)
    fresh(reference)
    states = two_states(controller.n)
    expected = [reference.step(*state).qdot_v.copy() for state in states]
    outcome = {0: {"ok": 0, "wrong": 0, "refused": 0}, 1: {"ok": 0, "wrong": 0, "refused": 0}}
    start = threading.Barrier(2)

    def run(k: int) -> None:
        start.wait()
        for _ in range(STEPS):
            try:
                result = controller.step(*states[k])
            except ConcurrentUseError:
                outcome[k]["refused"] += 1
                continue
            outcome[k]["ok" if np.allclose(result.qdot_v, expected[k], rtol=0, atol=1e-9) else "wrong"] += 1

    threads = [threading.Thread(target=run, args=(k,)) for k in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert outcome[0]["wrong"] == outcome[1]["wrong"] == 0, outcome
    assert outcome[0]["refused"] + outcome[1]["refused"] > 0, outcome  # they did overlap
    assert outcome[0]["ok"] + outcome[1]["ok"] > 0, outcome  # (one thread may get every turn: GIL scheduling)
    for state, value in zip(states, expected, strict=False):  # the workspace is intact
        np.testing.assert_allclose(controller.step(*state).qdot_v, value, rtol=0, atol=1e-9)


def rollout(controller, q0: np.ndarray, steps: int) -> np.ndarray:
    """q = q_v from q0: every step's whole output (doubles)."""
    controller.params = controller.default_parameters()
    controller.reset(q0)
    q = q0.copy()
    rows = []
    for _ in range(steps):
        result = controller.step(q, q)
        rows.append(result.raw[0].copy())
        q = q + controller.period * result.qdot_v
    return np.array(rows)


def test_a_controller_per_thread_is_bit_identical_to_one_thread(compiled):
    controller, _ = compiled(TABLE2)
    starts = [np.full(controller.n, 0.2), np.linspace(-0.5, 0.5, controller.n)]
    serial = [rollout(Controller(controller.folder), q0, 400) for q0 in starts]
    results: list = [None, None]

    def run(k: int) -> None:
        results[k] = rollout(Controller(controller.folder), starts[k], 400)

    threads = [threading.Thread(target=run, args=(k,)) for k in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for k in (0, 1):
        np.testing.assert_array_equal(results[k], serial[k])
