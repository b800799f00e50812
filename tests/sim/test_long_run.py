"""20 s versions of ``benchmarks/long_sim.py`` (the 120 s runs are the benchmark).

Table II with contact and release every 12 s (the reach target moved into and out of the
wall through the runtime parameters), and Table III with random pushes: completed, no NaN,
q_v inside the position limits, |qdot_v| within the velocity limit, the static torque
K (q_v - q) within the torque limit (by at most one step at the velocity limit), status 0 on
every step, and memory flat once settled (after the first 10 % or the log's second window:
Python heap under tracemalloc, resident set's steady growth per step, in both halves; see
the benchmark's docstrings for the exact checks); the logs stream to disk, as `taskdsl sim`
writes them. About 15 s here, compilation included.
"""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import long_sim
from taskdsl.sim.log import WINDOW_STEPS

DURATION = 20.0


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    return tmp_path_factory.mktemp("long_sim")


def test_table2_contact_and_release(build):
    figures = long_sim.table2_contact_cycles(DURATION, build=build)
    assert figures["rows"] == int(DURATION * 500)
    assert all(figures["checks"].values()), {k: v for k, v in figures.items() if k != "rss_samples_kb"}
    assert len(figures["contact_cycles"]) == 2  # pressed twice, released in between


def test_table3_random_pushes(build):
    figures = long_sim.cup_holding_pushes(DURATION, seed=7, build=build)
    assert figures["pushes"] >= 4
    assert all(figures["checks"].values()), {k: v for k, v in figures.items() if k != "rss_samples_kb"}


def test_the_rss_check_tells_a_leak_from_a_one_off_step():
    rate = 500.0  # Hz, the Table II spec's
    window = WINDOW_STEPS / rate  # s between the log's writes
    limit_kb_per_s = long_sim.RSS_BYTES_PER_STEP_LIMIT * rate / 1024
    times = np.arange(0.0, DURATION, long_sim.SAMPLE_EVERY)

    def rss_flat(kb_at) -> bool:
        rss = [(t, 200_000 + int(kb_at(t))) for t in times]
        return long_sim.memory_figures(rss, [(t, 0) for t in times], DURATION, rate)["rss_flat"]

    assert rss_flat(lambda t: 2200 * (t > 3 * window))  # the heap keeping a 2.2 MB block from the third write on
    assert not rss_flat(lambda t: 1.5 * limit_kb_per_s * t)  # a leak of 1.5 times the limit, every step
    assert not rss_flat(lambda t: 1.5 * limit_kb_per_s * window * (t // window))  # the same at every write
