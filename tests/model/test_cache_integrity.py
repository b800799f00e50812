"""Cached build products are used only while they match the digests recorded at build time.

Damaged entries (bit flips, truncation, files swapped within an entry or a whole entry
copied over another's, a lost executable bit) are rebuilt, or refused with a message that
names the folder, never used: before this, a flipped bit in a cached ``.casadi`` file gave
other kinematics, segfaults or a hang, and a swapped file an opposite command with status 0.
Cache folders that cannot be written (a file in their place, an immutable folder) give a
clear error instead of a traceback.

Every test works in a private cache (:mod:`tests.model.private_cache`); rebuilding the
functions of the 4-joint test robot takes a fraction of a second. The bridge executable is
never rebuilt here (2 minutes): with no compiler on PATH, a damaged bridge ends in the
"needs a C++ compiler" error, which shows it was set aside for a rebuild, not run.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from taskdsl import resources
from taskdsl.errors import ToolchainError
from taskdsl.model import Robot, bridge

ROOT = Path(__file__).resolve().parents[2]


def outputs(robot: Robot, seed: int = 0) -> list[np.ndarray]:
    """Every output of every function of the robot at a few random configurations."""
    functions = bridge.robot_functions(robot.model, robot.digest)
    rng = np.random.default_rng(seed)
    values = []
    for q in rng.uniform(robot.position_lower, robot.position_upper, (3, robot.nq)):
        for name in sorted(functions):
            values.extend(np.array(v) for v in functions[name].call([q]))
    return values


def pinocchio_agrees(robot: Robot, functions: dict) -> None:
    model, data = robot.model, robot.model.createData()
    q = (robot.position_lower + robot.position_upper) / 2 + 0.3
    pin.framesForwardKinematics(model, data, q)
    for i in range(model.nframes):
        p, rot, jac = (np.array(v) for v in functions[f"frame_{i}"](q))
        np.testing.assert_allclose(p.ravel(), data.oMf[i].translation, atol=1e-12)
        np.testing.assert_allclose(rot, data.oMf[i].rotation, atol=1e-12)
        np.testing.assert_allclose(
            jac, pin.computeFrameJacobian(model, data, q, i, pin.LOCAL_WORLD_ALIGNED), atol=1e-12
        )
    np.testing.assert_allclose(
        np.array(functions["gravity"].call([q])[0]).ravel(), pin.computeGeneralizedGravity(model, data, q), atol=1e-10
    )


def functions_entry(cache: Path) -> Path:
    (entry,) = [p for p in cache.iterdir() if p.name.startswith("functions-") and p.is_dir()]
    return entry


def flip_bits(entry: Path, seed: int) -> None:
    rng = np.random.default_rng(seed)
    files = sorted(entry.glob("*.casadi"))
    path = files[rng.integers(len(files))]
    data = bytearray(path.read_bytes())
    position = int(rng.integers(len(data)))
    data[position] ^= 1 << int(rng.integers(8))
    path.write_bytes(bytes(data))


def truncate(entry: Path, _seed: int) -> None:
    path = entry / "frame_2.casadi"
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def swap(entry: Path, _seed: int) -> None:
    # A cached function file copied over another's (gave the wrong tool kinematics).
    shutil.copyfile(entry / "frame_1.casadi", entry / "frame_4.casadi")


def empty(entry: Path, _seed: int) -> None:
    (entry / "gravity.casadi").write_bytes(b"")


def remove(entry: Path, _seed: int) -> None:
    (entry / "mass_matrix.casadi").unlink()


def flip_manifest(entry: Path, _seed: int) -> None:
    manifest = entry / resources.MANIFEST
    text = manifest.read_text()
    manifest.write_text(text.replace(text.splitlines()[1][:1], "0" if text.splitlines()[1][0] != "0" else "1", 1))


def remove_manifest(entry: Path, _seed: int) -> None:
    (entry / resources.MANIFEST).unlink()


DAMAGE = [(flip_bits, seed) for seed in range(8)] + [
    (truncate, 0),
    (swap, 0),
    (empty, 0),
    (remove, 0),
    (flip_manifest, 0),
    (remove_manifest, 0),
]


@pytest.mark.parametrize("damage,seed", DAMAGE, ids=lambda v: v.__name__ if callable(v) else str(v))
def test_damaged_function_files_are_rebuilt_never_used(
    private_cache: Path, three_link: Robot, damage, seed: int
) -> None:
    reference = outputs(three_link)
    pinocchio_agrees(three_link, bridge.robot_functions(three_link.model, three_link.digest))
    entry = functions_entry(private_cache)
    damage(entry, seed)
    assert resources.damage(entry) is not None
    after = outputs(three_link)  # rebuilt: the very same values, bit for bit
    assert len(after) == len(reference)
    for a, b in zip(after, reference, strict=False):
        np.testing.assert_array_equal(a, b)
    assert resources.damage(entry) is None


def test_an_entry_copied_over_another_robots_is_rebuilt(private_cache: Path, three_link: Robot, lwr4: Robot) -> None:
    reference = outputs(three_link)
    mine = functions_entry(private_cache)
    bridge.robot_functions(lwr4.model, lwr4.digest)
    (other,) = [p for p in private_cache.iterdir() if p.name.startswith("functions-") and p.is_dir() and p != mine]
    shutil.rmtree(mine)
    shutil.copytree(other, mine)  # digests consistent in themselves, but for another entry
    assert "names another entry" in resources.damage(mine)
    after = outputs(three_link)
    for a, b in zip(after, reference, strict=False):
        np.testing.assert_array_equal(a, b)


# --- the bridge executable -------------------------------------------------------------------


def bridge_entry(cache: Path) -> Path:
    return cache / f"bridge-{bridge.bridge_key()}"


def zero(path: Path) -> None:
    path.write_bytes(bytes(path.stat().st_size))


def not_executable(path: Path) -> None:
    path.chmod(0o644)


def flip_one_bit(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x10
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("damage", [zero, not_executable, flip_one_bit], ids=lambda f: f.__name__)
def test_damaged_bridge_is_not_run(private_cache: Path, monkeypatch: pytest.MonkeyPatch, damage) -> None:
    exe = bridge_entry(private_cache) / bridge.BRIDGE_EXE
    damage(exe)
    assert resources.damage(exe.parent) == f"{bridge.BRIDGE_EXE} changed after it was built"
    # With no compiler the rebuild stops before anything runs (a rebuild takes 2 minutes).
    monkeypatch.setattr(bridge.shutil, "which", lambda name: None)
    with pytest.raises(ToolchainError, match=r"needs a C\+\+ compiler"):
        bridge.ensure_bridge()


def test_bridge_of_an_older_taskdsl_is_kept_when_it_looks_whole(private_cache: Path, three_link: Robot) -> None:
    entry = bridge_entry(private_cache)
    (entry / resources.MANIFEST).unlink()
    assert resources.damage(entry) == resources.NO_MANIFEST
    assert bridge.ensure_bridge() == entry / bridge.BRIDGE_EXE
    assert resources.damage(entry) is None  # its digests are recorded now
    pinocchio_agrees(three_link, bridge.robot_functions(three_link.model, three_link.digest))


def test_zeroed_bridge_of_an_older_taskdsl_is_not_kept(private_cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    entry = bridge_entry(private_cache)
    (entry / resources.MANIFEST).unlink()
    zero(entry / bridge.BRIDGE_EXE)
    monkeypatch.setattr(bridge.shutil, "which", lambda name: None)
    with pytest.raises(ToolchainError, match=r"needs a C\+\+ compiler"):
        bridge.ensure_bridge()


# --- the simulation loop's library --------------------------------------------------------------


@pytest.fixture
def loop(private_cache: Path, monkeypatch: pytest.MonkeyPatch):
    pytest.importorskip("mujoco")
    from taskdsl.sim import loop

    monkeypatch.setattr(loop, "_lib", None)  # load from the private cache
    return loop


def test_damaged_sim_loop_library_is_rebuilt(loop) -> None:
    library = loop.library()
    library.write_bytes(library.read_bytes()[:1000])
    assert resources.damage(library.parent) is not None
    assert loop.library() == library
    assert resources.damage(library.parent) is None
    # The rebuilt library loads (in a child: this process may hold the first copy).
    code = f"import ctypes; ctypes.CDLL({str(library)!r}).impedance_loop_run"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_sim_loop_library_that_does_not_load_is_a_clear_error(loop) -> None:
    library = loop.library()
    library.write_bytes(b"not a shared library")
    resources._write_manifest(library.parent, library.parent.name)  # recorded as if built so
    with pytest.raises(ToolchainError, match=rf"cannot load the simulation loop library .*; delete {library.parent}"):
        loop._functions()


# --- cache folders that cannot be used -----------------------------------------------------------


def _clear_error(robot: Robot) -> str:
    with pytest.raises(ToolchainError) as info:
        bridge.robot_functions(robot.model, robot.digest)
    return str(info.value)


def test_cache_that_is_a_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, three_link: Robot) -> None:
    (tmp_path / "cache").write_text("not a folder")
    monkeypatch.setenv("TASKDSL_CACHE", str(tmp_path / "cache"))
    message = _clear_error(three_link)
    assert f"{tmp_path / 'cache'} is a file, not a folder; set TASKDSL_CACHE to a writable folder" in message


def test_cache_under_a_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, three_link: Robot) -> None:
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("TASKDSL_CACHE", str(tmp_path / "file" / "cache"))
    assert f"{tmp_path / 'file'} is a file, not a folder" in _clear_error(three_link)


@pytest.fixture
def immutable() -> Iterator:
    """immutable(folder): ``chattr +i`` (root cannot write there either), undone afterwards."""
    done: list[Path] = []

    def make(folder: Path) -> None:
        if (
            shutil.which("chattr") is None
            or subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode
        ):
            pytest.skip("chattr +i is not available here (a file in place of the folder is tested instead)")
        done.append(folder)

    yield make
    for folder in done:
        subprocess.run(["chattr", "-i", str(folder)], check=True)


def test_read_only_cache_uses_intact_entries_and_says_why_it_cannot_add_one(
    private_cache: Path, immutable, three_link: Robot, lwr4: Robot
) -> None:
    reference = outputs(three_link)
    immutable(private_cache)
    for a, b in zip(outputs(three_link), reference, strict=False):  # the existing entry is read as before
        np.testing.assert_array_equal(a, b)
    message = _clear_error(lwr4)  # lwr4 needs a new entry
    assert f"cannot write in {private_cache}" in message and "set TASKDSL_CACHE to a writable folder" in message


def test_damaged_entry_in_a_read_only_cache_is_refused_naming_it(
    private_cache: Path, immutable, three_link: Robot
) -> None:
    outputs(three_link)
    entry = functions_entry(private_cache)
    truncate(entry, 0)
    immutable(private_cache)
    immutable(entry)
    message = _clear_error(three_link)
    assert f"the build cache entry {entry} must be built (frame_2.casadi changed after it was built)" in message
    assert "TASKDSL_CACHE" in message


def test_cli_reports_an_unusable_cache_without_traceback(tmp_path: Path) -> None:
    (tmp_path / "cache").write_text("")
    result = subprocess.run(
        [sys.executable, "-m", "taskdsl", "validate", str(ROOT / "specs" / "rp_planar6r_sim1.yaml")],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "TASKDSL_CACHE": str(tmp_path / "cache")},
    )
    assert result.returncode != 0
    assert "Traceback" not in result.stderr
    assert f"{tmp_path / 'cache'} is a file, not a folder" in result.stderr
