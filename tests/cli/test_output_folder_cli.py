"""Every command that writes keeps to the output-folder rule: exit 2 and a located message,
nothing touched, for a folder taskdsl did not write or cannot write; no traceback."""

from __future__ import annotations

import contextlib
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import SPECS

TABLE2 = SPECS / "table2_point_to_point.yaml"


def run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "taskdsl", *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=600
    )


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def refused(result, where: str) -> None:
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    assert any(line.startswith(f"{where}: ") for line in result.stderr.splitlines()), result.stderr


@contextlib.contextmanager
def unwritable(folder: Path):
    """``folder`` made immutable (as root, whom permissions do not stop) or read-only."""
    if os.geteuid() == 0:
        if (
            shutil.which("chattr") is None
            or subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode
        ):
            pytest.skip("running as root without chattr +i: no folder is unwritable")
        try:
            yield
        finally:
            subprocess.run(["chattr", "-i", str(folder)], check=True)
    else:
        folder.chmod(0o555)
        try:
            yield
        finally:
            folder.chmod(0o755)


def test_compile_into_the_current_folder_of_ones_files_is_refused(tmp_path):
    (tmp_path / "thesis.tex").write_text("years of work")
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "run1.csv").write_text("1,2,3")
    before = snapshot(tmp_path)
    refused(run("compile", TABLE2, "-o", ".", cwd=tmp_path), ".")
    assert snapshot(tmp_path) == before and sorted(os.listdir(tmp_path)) == ["data", "thesis.tex"]


def test_compile_into_an_existing_folder_of_ones_files_is_refused(tmp_path):
    mine = tmp_path / "results"
    mine.mkdir()
    (mine / "fig.png").write_bytes(b"\x89PNG")
    result = run("compile", TABLE2, "-o", mine)
    refused(result, str(mine))
    assert "not a controller output taskdsl wrote" in result.stderr
    assert snapshot(mine) == {"fig.png": b"\x89PNG"}


@pytest.mark.parametrize("kind", ["file", "below a file", "symlink"])
def test_compile_to_a_file_or_a_link_is_a_clear_error(kind, tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    target = {
        "file": tmp_path / "notes.txt",
        "below a file": tmp_path / "notes.txt" / "ctl",
        "symlink": tmp_path / "link",
    }[kind]
    refused(run("compile", TABLE2, "-o", target), str(target))
    assert (tmp_path / "notes.txt").read_text() == "mine" and os.listdir(tmp_path / "real") == []


@pytest.mark.parametrize("inside", [False, True], ids=["the folder", "its parent"])
def test_compile_into_an_unwritable_folder_is_a_clear_error(inside, tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    target = locked / "ctl" if inside else locked
    with unwritable(locked):
        result = run("compile", TABLE2, "-o", target)
    refused(result, str(target))
    assert "cannot write in" in result.stderr and os.listdir(locked) == []


def test_sim_writes_into_a_new_folder_then_into_its_own_output_again(tmp_path):
    out = tmp_path / "run"
    old = os.umask(0o022)
    try:
        for _ in range(2):
            result = run("sim", TABLE2, "--duration", "0.02", "--out", out, "--no-progress")
            assert result.returncode == 0, result.stderr
    finally:
        os.umask(old)
    assert (out / "log.npz").exists() and (out / "controller" / "manifest.json").exists()
    assert stat.S_IMODE(out.stat().st_mode) == 0o755 and stat.S_IMODE((out / "log.csv").stat().st_mode) == 0o644


def test_sim_out_at_a_file_or_a_folder_of_ones_files_is_refused(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    refused(
        run("sim", TABLE2, "--duration", "0.02", "--out", tmp_path / "notes.txt", "--no-progress"),
        str(tmp_path / "notes.txt"),
    )
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "log.csv").write_text("my own log")
    result = run("sim", TABLE2, "--duration", "0.02", "--out", mine, "--no-progress")
    refused(result, str(mine))
    assert "not a taskdsl sim output" in result.stderr and snapshot(mine) == {"log.csv": b"my own log"}
    refused(run("sim", TABLE2, "--duration", "0.02", "--out", ".", "--no-progress", cwd=mine), ".")


def test_compare_out_at_a_folder_of_ones_files_or_a_sim_output_is_refused(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "compare.md").write_text("my own table")
    refused(
        run("compare", TABLE2, "--strategies", "cascade", "--duration", "0.02", "--out", mine, "--no-progress"),
        str(mine),
    )
    assert snapshot(mine) == {"compare.md": b"my own table"}
    sim_out = tmp_path / "sim"
    assert run("sim", TABLE2, "--duration", "0.02", "--out", sim_out, "--no-progress").returncode == 0
    before = snapshot(sim_out)
    refused(
        run("compare", TABLE2, "--strategies", "cascade", "--duration", "0.02", "--out", sim_out, "--no-progress"),
        str(sim_out),
    )
    assert snapshot(sim_out) == before
