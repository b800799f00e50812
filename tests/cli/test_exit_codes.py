"""Exit codes a script can use (issue 11.6): each class of failure has its own status,
defined once on the exception classes (``taskdsl.errors.EXIT_CODES``) and shown by
``--help`` and in the README. Every command runs as a subprocess, as a script would run it.

Status 130 (Ctrl-C) is checked with a real SIGINT in
``tests/sim/test_log_safety.py::test_ctrl_c_writes_the_partial_log_marked``.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from taskdsl.errors import (
    EXIT_CODES,
    CompileError,
    InternalError,
    SimulationError,
    SimulationUnstable,
    SpecError,
    TaskdslError,
    ToolchainError,
)
from taskdsl.resources import cache_dir
from taskdsl.sim.log import SimLog

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"
TABLE3 = SPECS / "table3_cup_holding.yaml"
TIMEOUT = 300


def run_cli(args: list[str], env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "taskdsl", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, **(env or {})},
        timeout=TIMEOUT,
    )


@pytest.fixture()
def private_cache(tmp_path):
    """A build cache holding only the C++ bridge (copied), so builds with another compiler
    start from nothing and leave the shared cache alone."""
    cache = tmp_path / "cache"
    cache.mkdir()
    for bridge in cache_dir().glob("bridge-*"):
        shutil.copytree(bridge, cache / bridge.name)
    return cache


def test_every_code_is_distinct_and_documented():
    codes = [code for code, _ in EXIT_CODES]
    assert len(set(codes)) == len(codes) and codes == sorted(codes)
    classes = (
        TaskdslError,
        SpecError,
        ToolchainError,
        CompileError,
        SimulationUnstable,
        SimulationError,
        InternalError,
    )
    assert {cls.exit_code for cls in classes} | {0, 130} == set(codes)
    help_text = run_cli(["--help"]).stdout
    readme = (ROOT / "README.md").read_text()
    for code, meaning in EXIT_CODES:
        assert re.search(rf"^\s+{code}\s+{re.escape(meaning)}$", help_text, re.M), (code, help_text)
        assert f"\n| {code} | {meaning} |\n" in readme, f"README's exit status table has no row {code} | {meaning}"
    assert "exit status:" in run_cli(["sim", "--help"]).stdout


def test_success_is_0():
    assert run_cli(["validate", str(TABLE3)]).returncode == 0


def test_a_spec_error_is_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(TABLE3.read_text().replace("type: orientation", "type: orientatoin"))
    result = run_cli(["validate", str(bad)])
    assert result.returncode == SpecError.exit_code == 2 and result.stderr.startswith(f"{bad}:")


def test_a_usage_error_is_2():
    result = run_cli(["compile", str(TABLE3), "--no-such-option"])
    assert result.returncode == 2 and "usage: taskdsl" in result.stderr


def test_a_missing_compiler_is_3(tmp_path, private_cache):
    empty = tmp_path / "bin"
    empty.mkdir()
    result = run_cli(
        ["compile", str(TABLE3), "-o", str(tmp_path / "out")],
        env={"CC": "/nonexistent/cc", "PATH": str(empty), "TASKDSL_CACHE": str(private_cache)},
    )
    assert result.returncode == ToolchainError.exit_code == 3, result.stderr
    assert "no C compiler found" in result.stderr and "Traceback" not in result.stderr


def test_a_failed_c_build_is_4(tmp_path, private_cache):
    failing = tmp_path / "failing-cc"
    failing.write_text("#!/bin/sh\necho 'cc: this compiler always fails' >&2\nexit 1\n")
    failing.chmod(0o755)
    result = run_cli(
        ["compile", str(TABLE3), "-o", str(tmp_path / "out")],
        env={"CC": str(failing), "TASKDSL_CACHE": str(private_cache)},
    )
    assert result.returncode == CompileError.exit_code == 4, result.stderr
    assert "C build failed" in result.stderr and "this compiler always fails" in result.stderr


def test_an_unstable_simulation_is_5(tmp_path):
    # specs/fig5_rho0.yaml is not reported unstable (its QP stays bounded with rho = 1e-6):
    # a push of 100 kN on the wrist throws the arm past any sane joint speed instead.
    spec = tmp_path / "shoved.yaml"
    spec.write_text(TABLE3.read_text().replace("force: [15 N, 15 N, 0]", "force: [1e5 N, 1e5 N, 0]"))
    result = run_cli(["sim", str(spec), "--out", str(tmp_path / "out"), "--no-progress"])
    assert result.returncode == SimulationUnstable.exit_code == 5, result.stderr
    assert "the simulation went unstable at t = " in result.stderr and "Traceback" not in result.stderr
    log = SimLog.load(tmp_path / "out")
    assert log.partial and not log.meta["completed"] and "went unstable" in log.meta["error"]
    assert "partial: true, stopped at t = " in result.stdout


def test_a_simulation_that_cannot_run_here_is_6(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "taskdsl",
            "sim",
            str(TABLE3),
            "--duration",
            "0.1",
            "--out",
            str(tmp_path),
            "--viewer",
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=TIMEOUT,
    )
    assert result.returncode == SimulationError.exit_code == 6, result.stderr
    assert "--viewer needs a display" in result.stderr


def test_a_file_that_cannot_be_written_is_1():
    # stdout on a full device: the schema cannot be written (an OSError, not a spec error).
    with open("/dev/full", "w") as full:
        result = subprocess.run(
            [sys.executable, "-m", "taskdsl", "schema"],
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
            timeout=TIMEOUT,
        )
    assert result.returncode == TaskdslError.exit_code == 1, result.stderr
    assert "No space left on device" in result.stderr and "Traceback" not in result.stderr


def test_an_unexpected_exception_is_an_internal_error_70():
    # A bug stands in as a command that divides by zero.
    code = "import sys, taskdsl.cli as cli; cli._cmd_schema = lambda args: 1 / 0; sys.exit(cli.main(['schema']))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=TIMEOUT)
    assert result.returncode == InternalError.exit_code == 70
    assert (
        "ZeroDivisionError" in result.stderr and "internal error" in result.stderr and "please report" in result.stderr
    )
