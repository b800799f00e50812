"""The compiler's output folder: contents, stamps, determinism, reuse, the example main."""

from __future__ import annotations

import json
import os
import subprocess

import pytest

from taskdsl import pipeline
from taskdsl.errors import SpecError
from taskdsl.model import load_robot
from tests.conftest import SHIPPED_SPECS, SPECS

TABLE2 = SPECS / "table2_point_to_point.yaml"


@pytest.fixture(scope="module")
def table2_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("compile") / "table2"
    pipeline.compile(TABLE2, out)
    return out


@pytest.mark.parametrize("spec", SHIPPED_SPECS, ids=lambda p: p.stem)
def test_every_shipped_spec_compiles_and_steps(spec, compiled):
    controller, hierarchy = compiled(spec)
    q0 = [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0][: controller.n]
    # Inside the robot's own joint range (the xArm7's joint 4 starts at -0.19 rad).
    loaded = pipeline.load(spec)
    robot = load_robot(loaded.robot, loaded.base_dir)
    q0 = [min(max(q, lo), hi) for q, lo, hi in zip(q0, robot.position_lower, robot.position_upper, strict=True)]
    controller.reset(q0)
    result = controller.step(q0, q0)
    assert result.status == 0, result.level_status
    assert len(result.level_status) == len(hierarchy.levels)


def test_output_folder_has_the_documented_files_all_stamped(table2_dir):
    manifest = json.loads((table2_dir / "manifest.json").read_text())
    prefix = manifest["prefix"]
    for name in (
        f"{prefix}.c",
        f"{prefix}.h",
        f"{prefix}_problem.c",
        f"{prefix}_problem.h",
        "example_main.c",
        manifest["library"],
        "README.txt",
    ):
        assert (table2_dir / name).exists(), name
    for name in (
        f"{prefix}.c",
        f"{prefix}.h",
        f"{prefix}_problem.c",
        f"{prefix}_problem.h",
        "example_main.c",
        "README.txt",
    ):
        head = (table2_dir / name).read_text().splitlines()[0]
        assert "DO NOT EDIT" in head and manifest["spec_digest"] in head, name
    assert manifest["n"] == 7 and manifest["rows"] == 14
    assert [level["dim"] for level in manifest["levels"]] == [1, 3, 3, 7]
    names = [p["name"] for p in manifest["parameters"]]
    for expected in (
        "controller.regularization",
        "controller.stiffness",
        "limits.torque",
        "contact_force.min",
        "reach.max",
        "posture.gain",
        "keep_orientation.reference",
    ):
        assert expected in names


def test_generated_library_needs_only_libc_and_libm(table2_dir):
    manifest = json.loads((table2_dir / "manifest.json").read_text())
    needed = subprocess.run(
        ["readelf", "-d", str(table2_dir / manifest["library"])], capture_output=True, text=True
    ).stdout
    libraries = sorted(line.split("[")[1].split("]")[0] for line in needed.splitlines() if "(NEEDED)" in line)
    assert set(libraries) <= {"libc.so.6", "libm.so.6"}, libraries


def test_generation_is_deterministic(tmp_path):
    first, second = tmp_path / "a", tmp_path / "b"
    pipeline.compile(TABLE2, first)
    pipeline.compile(TABLE2, second)
    for path in first.rglob("*"):
        if path.is_file() and path.suffix in (".c", ".h", ".hpp", ".in", ".json", ".txt"):
            assert path.read_bytes() == (second / path.relative_to(first)).read_bytes(), path.name


def test_unchanged_spec_reuses_the_build_and_a_change_rebuilds(tmp_path):
    out = tmp_path / "ctl"
    pipeline.compile(TABLE2, out)
    manifest = json.loads((out / "manifest.json").read_text())
    library = out / manifest["library"]
    stamp = library.stat().st_mtime_ns
    pipeline.compile(TABLE2, out)
    assert library.stat().st_mtime_ns == stamp
    changed = tmp_path / "changed.yaml"
    changed.write_text(TABLE2.read_text().replace("gain: 100", "gain: 50"))
    pipeline.compile(changed, out)
    assert json.loads((out / "manifest.json").read_text())["spec_digest"] != manifest["spec_digest"]


def test_failed_compile_writes_nothing(tmp_path):
    out = tmp_path / "ctl"
    bad = tmp_path / "bad.yaml"
    bad.write_text(TABLE2.read_text().replace("frame: tool", "frame: tool0", 1))
    with pytest.raises(SpecError) as error:
        pipeline.compile(bad, out)
    assert "unknown frame 'tool0'" in str(error.value) and "available:" in str(error.value)
    assert not out.exists() and list(tmp_path.iterdir()) == [bad]


def test_example_main_builds_with_one_cc_command_and_runs(table2_dir):
    manifest = json.loads((table2_dir / "manifest.json").read_text())
    build = subprocess.run(manifest["example_build"], shell=True, cwd=table2_dir, capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    run = subprocess.run(
        ["./example"], cwd=table2_dir, capture_output=True, text=True, env={**os.environ, "LD_LIBRARY_PATH": ""}
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("status 0 after 1000 steps")
    assert "reach:" in run.stdout and "posture:" in run.stdout
