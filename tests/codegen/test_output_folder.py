"""The compiler's output folder: only taskdsl's own folders replaced, atomically, loadable as themselves.

Compiles that must not share this process's loaded libraries (a damaged file, concurrent
runs, a killed run) go through the command line in a subprocess.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import socket
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from taskdsl import outdir, pipeline
from taskdsl.errors import CompileError, SpecError, TaskdslError
from taskdsl.outdir import SCRATCH_MARKER, check_target, file_sha256
from taskdsl.resources import cache_dir
from taskdsl.runtime import Controller
from tests.conftest import SPECS

TABLE2 = SPECS / "table2_point_to_point.yaml"
Q0 = np.array([0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0])


def cli(*args, cwd=None, env=None):
    return subprocess.run(
        [sys.executable, "-m", "taskdsl", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=600,
    )


def manifest(folder: Path) -> dict:
    return json.loads((folder / "manifest.json").read_text())


def edited_spec(tmp_path: Path, target: str) -> Path:
    """Table II with another reach target, under the same spec name."""
    path = tmp_path / f"edited_{len(list(tmp_path.glob('edited_*')))}.yaml"
    path.write_text(TABLE2.read_text().replace("target: [0.8, 0.0, 0.3]", f"target: {target}"))
    return path


def leftovers(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


@contextlib.contextmanager
def undeletable(folder: Path, root: Path):
    """Make the entries of ``folder`` undeletable (immutable as root, read-only otherwise).

    On exit every folder of that name below ``root`` is made writable again (the folder
    moves when its output is swapped out).
    """
    relative = folder.relative_to(root).parts[1:]
    if os.geteuid() == 0:
        if (
            shutil.which("chattr") is None
            or subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode
        ):
            pytest.skip("running as root without chattr +i: no way to make a file undeletable")
    else:
        folder.chmod(0o555)
    try:
        yield
    finally:
        for moved in root.glob(str(Path("*", *relative))):
            if os.geteuid() == 0:
                subprocess.run(["chattr", "-i", str(moved)], check=True)
            else:
                moved.chmod(0o755)


# -- item 1: what may be replaced ------------------------------------------------------
def test_a_folder_of_user_files_is_refused_and_left_untouched(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    with pytest.raises(SpecError) as error:
        pipeline.compile(TABLE2, mine)
    assert str(error.value).startswith(f"{mine}: is not empty and not a controller output")
    assert sorted(os.listdir(mine)) == ["notes.txt"] and (mine / "notes.txt").read_text() == "mine"
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("where", [".", "..", "/", "~"])
def test_the_current_folder_its_ancestors_home_and_root_are_refused(where, tmp_path, monkeypatch):
    inner = tmp_path / "a" / "b"
    inner.mkdir(parents=True)
    monkeypatch.chdir(inner)
    with pytest.raises(SpecError, match="current folder or one of its parents|home or the root folder"):
        check_target(Path(where).expanduser())


def test_a_previous_output_is_replaced_but_not_if_the_user_added_a_file(tmp_path):
    out = tmp_path / "ctl"
    pipeline.compile(TABLE2, out)
    (out / "example").write_text("built by the documented command: replaceable")
    controller = pipeline.compile(edited_spec(tmp_path, "[0.5, 0.2, 0.6]"), out)
    assert controller.manifest["spec_digest"] == manifest(out)["spec_digest"]
    assert not (out / "example").exists()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(SpecError, match=r"holds files taskdsl did not write \(notes.txt\)"):
        pipeline.compile(TABLE2, out)
    assert (out / "notes.txt").read_text() == "mine" and manifest(out)["spec_digest"] == controller.manifest[
        "spec_digest"
    ]


def test_a_folder_with_a_damaged_manifest_is_not_replaced(tmp_path):
    out = tmp_path / "ctl"
    pipeline.compile(TABLE2, out)
    text = (out / "manifest.json").read_text()
    (out / "manifest.json").write_text(text[: len(text) // 2])
    before = sorted(os.listdir(out))
    with pytest.raises(SpecError, match="manifest.json is unreadable or not taskdsl's"):
        pipeline.compile(TABLE2, out)
    assert sorted(os.listdir(out)) == before


def test_a_sim_folder_from_before_the_marker_is_recognised_by_its_names(tmp_path):
    from taskdsl.sim.cli import SIM_OUTPUTS

    run = tmp_path / "run"
    pipeline.compile(TABLE2, run / "controller")
    (run / "log.csv").write_text("t\n")
    assert check_target(run, "sim", SIM_OUTPUTS) == run
    (run / "notes.txt").write_text("mine")
    with pytest.raises(SpecError, match="not a taskdsl sim output"):
        check_target(run, "sim", SIM_OUTPUTS)


def test_output_gets_the_users_normal_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        out = tmp_path / "new" / "ctl"
        pipeline.compile(TABLE2, out)
    finally:
        os.umask(old)
    assert stat.S_IMODE(out.stat().st_mode) == 0o755
    assert stat.S_IMODE((out / "manifest.json").stat().st_mode) == 0o644
    assert stat.S_IMODE((out / manifest(out)["library"]).stat().st_mode) == 0o755
    assert stat.S_IMODE((out / "daqp").stat().st_mode) & 0o055 == 0o055  # others may read it


def test_an_up_to_date_folder_is_only_read_so_it_may_be_read_only(tmp_path):
    out = tmp_path / "ctl"
    pipeline.compile(TABLE2, out)
    with undeletable(out, tmp_path):
        controller = pipeline.compile(TABLE2, out)
    controller.reset(Q0)
    assert controller.step(Q0, Q0).ok


# -- item 2: each build loadable as itself ---------------------------------------------
def test_same_process_recompiles_of_an_edited_spec_step_the_new_target(tmp_path):
    out = tmp_path / "ctl"
    controllers = []
    for target in ([0.8, 0.0, 0.3], [0.5, 0.2, 0.6], [0.6, -0.1, 0.5]):
        controller = pipeline.compile(edited_spec(tmp_path, str(target)), out)
        controller.reset(Q0)
        reach = controller.step(Q0, Q0).tasks["reach"]
        np.testing.assert_allclose(reach.lower, target)
        np.testing.assert_allclose(reach.upper, target)
        assert (
            controller.manifest["library"]
            == f"libtd_table2_point_to_point-{controller.manifest['spec_digest'][:16]}.so"
        )
        controllers.append(controller)  # kept alive: each keeps its own library loaded
    assert len({c.manifest["library"] for c in controllers}) == 3


def test_a_library_that_is_not_the_manifests_build_is_refused(tmp_path):
    first, second = tmp_path / "first", tmp_path / "second"
    pipeline.compile(TABLE2, first)
    pipeline.compile(edited_spec(tmp_path, "[0.5, 0.2, 0.6]"), second)
    data = manifest(second)
    data["spec_digest"] = manifest(first)["spec_digest"]  # the manifest of another build
    (second / "manifest.json").write_text(json.dumps(data))
    with pytest.raises(TaskdslError, match="the loaded library is build"):
        Controller(second)


# -- item 3: atomic swap ---------------------------------------------------------------
def test_concurrent_compiles_into_one_folder_all_succeed(tmp_path):
    out = tmp_path / "ctl"
    specs = [edited_spec(tmp_path, t) for t in ("[0.8, 0.0, 0.3]", "[0.5, 0.2, 0.6]", "[0.6, -0.1, 0.5]")]
    for _round in range(2):
        runs = [
            subprocess.Popen(
                [sys.executable, "-m", "taskdsl", "compile", str(s), "-o", str(out), "--force"],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            for s in specs
        ]
        results = [(run.wait(timeout=600), *run.communicate()) for run in runs]
        for code, _stdout, stderr in results:
            assert code == 0 and "Traceback" not in stderr, stderr
        data = manifest(out)
        assert file_sha256(out / data["library"]) == data["library_sha256"]
        assert sorted(os.listdir(out)) == data["files"]
        assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_without_an_atomic_exchange_the_old_folder_is_moved_aside_first(tmp_path, monkeypatch):
    monkeypatch.setattr(outdir, "_exchange", lambda a, b: False)  # as on a file system without it
    out = tmp_path / "ctl"
    pipeline.compile(TABLE2, out)
    controller = pipeline.compile(edited_spec(tmp_path, "[0.5, 0.2, 0.6]"), out)
    controller.reset(Q0)
    np.testing.assert_allclose(controller.step(Q0, Q0).tasks["reach"].lower, [0.5, 0.2, 0.6])
    assert leftovers(tmp_path) == []


def test_an_undeletable_old_folder_keeps_the_new_build_in_place(tmp_path):
    out = tmp_path / "ctl"
    assert cli("compile", TABLE2, "-o", out).returncode == 0
    old_library = manifest(out)["library"]
    with undeletable(out / "daqp" / "include", tmp_path):
        result = cli("compile", edited_spec(tmp_path, "[0.5, 0.2, 0.6]"), "-o", out)
        assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr
        assert "could not be deleted and is left in" in result.stderr
        data = manifest(out)
        assert data["library"] != old_library and file_sha256(out / data["library"]) == data["library_sha256"]
        aside = [p for p in tmp_path.iterdir() if p.name.startswith(".ctl.")]
        assert len(aside) == 1 and (aside[0] / "daqp" / "include").is_dir()
    controller = Controller(out)
    controller.reset(Q0)
    np.testing.assert_allclose(controller.step(Q0, Q0).tasks["reach"].lower, [0.5, 0.2, 0.6])
    # The next run removes the leftover once it can.
    assert cli("compile", TABLE2, "-o", out).returncode == 0
    assert leftovers(tmp_path) == []


# -- item 4: damaged folders are rebuilt -----------------------------------------------
@pytest.mark.parametrize("damage", ["truncated", "zeroed"])
def test_a_damaged_library_is_rebuilt_not_trusted(damage, tmp_path):
    out = tmp_path / "ctl"
    assert cli("compile", TABLE2, "-o", out).returncode == 0
    library = out / manifest(out)["library"]
    size = library.stat().st_size
    with open(library, "r+b") as file:
        if damage == "truncated":
            file.truncate(size // 2)
        else:
            file.write(bytes(size))
    with pytest.raises(TaskdslError, match="damaged"):
        Controller(out)  # refused before dlopen (never loaded in this process)
    result = cli("compile", TABLE2, "-o", out)
    assert result.returncode == 0, result.stderr
    assert "up to date" not in result.stderr
    assert file_sha256(library) == manifest(out)["library_sha256"] and library.stat().st_size == size


# -- item 6: stale scratch folders and a damaged DAQP cache ----------------------------
def _dead_pid() -> int:
    process = subprocess.Popen([sys.executable, "-c", "pass"])
    process.wait()
    return process.pid


def test_stale_scratch_folders_of_taskdsl_are_removed_and_others_kept(tmp_path):
    out = tmp_path / "ctl"
    dead = tmp_path / f".ctl.taskdsl-tmp.{_dead_pid()}.0a1b2c"
    alive = tmp_path / f".ctl.taskdsl-tmp.{os.getppid()}.0a1b2d"
    unmarked = tmp_path / f".ctl.taskdsl-tmp.{_dead_pid()}.0a1b2e"
    for folder in (dead, alive, unmarked):
        folder.mkdir()
        (folder / "half.c").write_text("")
    for folder in (dead, alive):
        (folder / SCRATCH_MARKER).write_text("{}\n")
    pipeline.compile(TABLE2, out)
    assert not dead.exists()
    assert alive.exists() and unmarked.exists()


def test_an_old_scratch_folder_is_removed_even_if_its_pid_is_in_use(tmp_path):
    old = tmp_path / f".ctl.taskdsl-tmp.{os.getppid()}.0a1b2f"
    old.mkdir()
    (old / SCRATCH_MARKER).write_text(json.dumps({"pid": os.getppid(), "host": socket.gethostname()}))
    outdir.remove_stale_scratch(tmp_path / "ctl")
    assert old.exists()  # its process may still be building
    hours_ago = time.time() - 2 * outdir.STALE_AFTER_S
    os.utime(old, (hours_ago, hours_ago))
    outdir.remove_stale_scratch(tmp_path / "ctl")
    assert not old.exists()


def test_a_compile_killed_midway_leaves_a_scratch_folder_the_next_run_removes(tmp_path):
    out = tmp_path / "ctl"
    run = subprocess.Popen(
        [sys.executable, "-m", "taskdsl", "compile", str(TABLE2), "-o", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        for _ in range(600):  # at most 60 s
            if any(p.name.startswith(".ctl.taskdsl-tmp.") for p in tmp_path.iterdir()) or run.poll() is not None:
                break
            time.sleep(0.1)
        run.send_signal(signal.SIGKILL)
    finally:
        run.wait(timeout=60)
    scratch = [p for p in tmp_path.iterdir() if p.name.startswith(".ctl.taskdsl-tmp.")]
    if not scratch:
        pytest.skip("the compile finished before it could be killed")
    assert not out.exists()
    assert cli("compile", TABLE2, "-o", out).returncode == 0
    assert leftovers(tmp_path) == [] and (out / "manifest.json").exists()


@pytest.fixture
def private_cache(tmp_path, monkeypatch):
    """A cache of its own (the bridge, symbolic functions and DAQP copied from the shared one)."""
    shared, private = cache_dir(), tmp_path / "cache"
    private.mkdir()
    for folder in [*shared.glob("bridge-*"), *shared.glob("functions-*"), *shared.glob("daqp-*")]:
        if folder.is_dir():
            shutil.copytree(folder, private / folder.name, symlinks=True)
    monkeypatch.setenv("TASKDSL_CACHE", str(private))
    return private


def test_a_damaged_cached_daqp_library_is_rebuilt(tmp_path, private_cache):
    pipeline.compile(TABLE2, tmp_path / "ctl")
    (archive,) = private_cache.glob("daqp-*/libdaqp.a")
    good = file_sha256(archive)
    archive.write_bytes(b"!<arch>\n" + bytes(archive.stat().st_size - 8))
    controller = pipeline.compile(TABLE2, tmp_path / "ctl", force=True)
    assert file_sha256(archive) == good
    controller.reset(Q0)
    assert controller.step(Q0, Q0).ok


def test_a_link_failure_names_the_cache_folder_to_clear(tmp_path, private_cache):
    pipeline.compile(TABLE2, tmp_path / "ctl")
    (archive,) = private_cache.glob("daqp-*/libdaqp.a")
    archive.write_bytes(b"not an archive")  # damaged together with its recorded digest
    sums = archive.parent / "SHA256SUMS"
    sums.write_text(re.sub(r"^[0-9a-f]{64}(?= - libdaqp\.a$)", file_sha256(archive), sums.read_text(), flags=re.M))
    with pytest.raises(CompileError, match=f"delete {archive.parent} and taskdsl rebuilds it"):
        pipeline.compile(edited_spec(tmp_path, "[0.5, 0.2, 0.6]"), tmp_path / "ctl")
    assert manifest(tmp_path / "ctl")["library_sha256"]  # the previous build is still in place
