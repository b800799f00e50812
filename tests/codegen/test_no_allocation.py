"""The compiled step allocates nothing: malloc, calloc, realloc and free counted around it.

The harness ``codegen/harness/step_harness.c`` is linked with the generated sources and
the static DAQP library under ``-Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=free``
(every call from the controller's code goes through its counters), and switches counting
on only around the step loop, after ``create``.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np

from taskdsl.codegen.build import CFLAGS, compiler, daqp_library

ROOT = Path(__file__).resolve().parents[2]
HARNESS = ROOT / "codegen" / "harness" / "step_harness.c"
TABLE2 = ROOT / "specs" / "table2_point_to_point.yaml"
STEPS = 10_000


def _counting_harness(folder: Path, exe: Path) -> Path:
    manifest = json.loads((folder / "manifest.json").read_text())
    prefix = manifest["prefix"]
    command = [
        compiler(),
        *CFLAGS,
        f"-DTD_PREFIX={prefix}",
        f'-DTD_HEADER="{prefix}.h"',
        f"-DTD_N={manifest['n']}",
        f"-DTD_NP={manifest['parameter_count']}",
        "-DTD_COUNT_ALLOC",
        "-I",
        str(folder),
        "-I",
        str(folder / "daqp" / "include"),
        str(HARNESS),
        str(folder / f"{prefix}.c"),
        str(folder / f"{prefix}_problem.c"),
        str(daqp_library()),
        "-Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=free",
        "-lm",
        "-o",
        str(exe),
    ]
    result = subprocess.run(command, capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr
    return exe


def _write_states(controller, path: Path, count: int) -> None:
    """Random states within the limits, |K (q_v - q)| below the torque limit (harness layout)."""
    rng = np.random.default_rng(3)
    n = controller.n
    lower = controller.parameter("limits.position_lower").ravel()
    upper = controller.parameter("limits.position_upper").ravel()
    reach = 0.8 * controller.parameter("limits.torque").ravel() / controller.parameter("controller.stiffness").ravel()
    q = lower + (upper - lower) * rng.uniform(0.05, 0.95, (count, n))
    q_v = q + reach * rng.uniform(-1.0, 1.0, (count, n))
    qdot_prev = 0.5 * controller.parameter("limits.velocity").ravel() * rng.uniform(-1.0, 1.0, (count, n))
    p = np.array([controller.initial_parameters(q_v[k]) for k in range(count)])
    with open(path, "wb") as f:
        np.array([n, p.shape[1], count], dtype=np.int64).tofile(f)
        for array in (q, q_v, qdot_prev, p):
            array.astype(np.float64).tofile(f)


def test_step_allocates_nothing_over_10000_steps(compiled, tmp_path):
    controller, _ = compiled(TABLE2)
    exe = _counting_harness(controller.folder, tmp_path / "alloc_harness")
    states = tmp_path / "states.bin"
    count = 500
    _write_states(controller, states, count)

    result = subprocess.run(
        [str(exe), str(states), "100", str(STEPS // count)], capture_output=True, text=True, check=False
    )

    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["calls"] == STEPS
    counts = {key: report[key] for key in ("malloc", "calloc", "realloc", "free", "bytes")}
    assert counts == {"malloc": 0, "calloc": 0, "realloc": 0, "free": 0, "bytes": 0}


def test_counter_sees_the_allocations_of_create(compiled, tmp_path):
    """The wrap is live: create, counted apart, does allocate (so a step that did would show)."""
    controller, _ = compiled(TABLE2)
    exe = _counting_harness(controller.folder, tmp_path / "alloc_harness")
    states = tmp_path / "states.bin"
    _write_states(controller, states, 10)

    result = subprocess.run([str(exe), str(states), "0", "1"], capture_output=True, text=True, check=False)

    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout.strip().splitlines()[-1])["create_allocations"] > 0
