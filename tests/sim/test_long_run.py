"""20 s versions of ``benchmarks/long_sim.py`` (the 120 s runs are the benchmark).

Table II with contact and release every 12 s (the reach target moved into and out of the
wall through the runtime parameters), and Table III with random pushes: completed, no NaN,
q_v inside the position limits, |qdot_v| within the velocity limit, the static torque
K (q_v - q) within the torque limit (by at most one step at the velocity limit), status 0 on
every step, and memory flat once settled (after the first 10 % or the log's second window:
Python heap under tracemalloc, resident set per step; see the benchmark's docstring for the
exact checks); the logs stream to disk, as `taskdsl sim` writes them. About 15 s here,
compilation included.
"""

from __future__ import annotations

import pytest

from benchmarks import long_sim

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
