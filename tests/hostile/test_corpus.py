"""Hostile spec files: every one is refused with located errors, exit 2, no traceback, fast.

The corpus (``corpus/*.yaml``) holds malformed and adversarial specs: wrong types, huge,
NaN and infinite numbers, cyclic and duplicate names, deep nesting, unknown keys,
expression tasks that try Python (``__import__``, attribute access, ``lambda``) or unknown
functions, bytes that are not UTF-8, YAML bombs (aliases, merge keys), and robot files that
are not URDF. Each file starts with ``# class: <class>; expect: <phrase>``; ``-`` means any
located message will do. To add a case, drop a file with such a first line.

For every file, in-process (``taskdsl.cli.main``, so interpreter start-up is not timed):

* ``validate`` and ``compile -o DIR`` return 2 and raise nothing;
* every line on stderr is ``<file>:<line>:<col>: <message>`` (no traceback, nothing else),
  and one of them contains the expected phrase;
* each call takes under :data:`TIME_LIMIT` (the robot model is loaded once beforehand);
* ``compile`` leaves the output folder as it was (a sentinel file survives, nothing is
  added) and leaves nothing next to it.

One real subprocess per class checks the same at the process level (exit status 2, no
``Traceback``). Files too big to commit (a 20 MB spec) are generated into a temporary folder.
Cases that fail today are marked ``xfail(strict=True)`` with the reason (KNOWN_BUGS).
"""

from __future__ import annotations

import contextlib
import io
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from taskdsl.cli import main
from tests.conftest import SPECS

CORPUS = Path(__file__).parent / "corpus"
FILES = sorted(CORPUS.glob("*.yaml"))
TIME_LIMIT = 1.0  # s per in-process call
# A hanging case is cut off after this long so that it fails instead of stalling the suite
# (the merge-key bomb grows by ~40 MB/s; 3 s keep it below ~150 MB).
GUARD = 3.0
PROGRESS = re.compile(r"^taskdsl: (?!error)")
HEADER = re.compile(r"^# class: (?P<cls>\w+); expect: (?P<expect>.*)$")

KNOWN_BUGS: dict[str, str] = {}  # corpus files that fail today (none): strict xfails with the reason


def corpus_params() -> list:
    """One pytest parameter per corpus file; the known bugs are strict xfails."""
    return [
        pytest.param(
            path,
            id=path.stem,
            marks=[pytest.mark.xfail(strict=True, reason=KNOWN_BUGS[path.stem])] if path.stem in KNOWN_BUGS else [],
        )
        for path in FILES
    ]


def header(path: Path) -> tuple[str, str]:
    first = path.read_bytes().split(b"\n", 1)[0].decode("latin-1")
    match = HEADER.match(first)
    assert match, f"{path.name}: first line must be '# class: <class>; expect: <phrase>'"
    return match["cls"], match["expect"].strip()


class _Hung(BaseException):
    """Raised by the guard timer (a BaseException, so that no handler swallows it)."""


@contextlib.contextmanager
def guard(seconds: float):
    """Interrupt the block after ``seconds`` (SIGALRM; pure-Python loops are interruptible)."""

    def fire(signum, frame):
        raise _Hung(f"still running after {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def run_cli(args: list[str]) -> tuple[int, str, str, float]:
    """``taskdsl.cli.main(args)`` in this process: (exit status, stdout, stderr, seconds)."""
    out, err = io.StringIO(), io.StringIO()
    start = time.perf_counter()
    with guard(GUARD), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(args)
    return status, out.getvalue(), err.getvalue(), time.perf_counter() - start


def assert_located(path: Path, stderr: str, expect: str) -> None:
    # `compile` reports its passes as "taskdsl: <pass>"; "taskdsl: error: ..." is an unlocated error.
    lines = [line for line in stderr.splitlines() if line.strip() and not PROGRESS.match(line)]
    assert lines, "no message on stderr"
    assert "Traceback" not in stderr
    prefix = re.compile(rf"^{re.escape(str(path))}:\d+:\d+: \S")
    unlocated = [line for line in lines if not prefix.match(line)]
    assert not unlocated, f"lines without {path.name}:line:col: {unlocated[:3]}"
    if expect != "-":
        assert any(expect in line for line in lines), f"no message contains {expect!r}: {lines[:3]}"


def assert_validate_refuses(path: Path, expect: str) -> str:
    """``taskdsl validate path``: exit 2, located messages (one containing ``expect``), in
    time. Returns stdout."""
    status, stdout, stderr, seconds = run_cli(["validate", str(path)])
    assert status == 2
    assert_located(path, stderr, expect)
    assert seconds < TIME_LIMIT, f"{seconds:.2f} s"
    return stdout


@pytest.fixture(scope="module", autouse=True)
def warm():
    """Import every layer and load the robot model once, so that the timings are of the checks."""
    status, _, err, _ = run_cli(["validate", str(SPECS / "table2_point_to_point.yaml")])
    assert status == 0, err


def test_corpus_is_large_and_described():
    assert len(FILES) >= 40
    classes = {header(path)[0] for path in FILES}
    assert {"wrong_type", "numbers", "names", "nesting", "unknown_key", "expression", "encoding", "bomb"} <= classes


@pytest.mark.parametrize("path", corpus_params())
def test_validate_refuses_with_located_errors(path):
    assert assert_validate_refuses(path, header(path)[1]) == ""


@pytest.mark.parametrize("path", corpus_params())
def test_compile_refuses_and_writes_nothing(path, tmp_path):
    _, expect = header(path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "sentinel.txt").write_text("keep me")
    status, _, stderr, seconds = run_cli(["compile", str(path), "-o", str(out)])
    assert status == 2
    assert_located(path, stderr, expect)
    assert seconds < TIME_LIMIT, f"{seconds:.2f} s"
    assert sorted(p.name for p in out.iterdir()) == ["sentinel.txt"]
    assert (out / "sentinel.txt").read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no scratch folder left
    fresh = tmp_path / "fresh"
    status, _, _, _ = run_cli(["compile", str(path), "-o", str(fresh)])
    assert status == 2 and not fresh.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_nothing_was_executed():
    # key_python_tag.yaml asks PyYAML to run os.system('touch /tmp/taskdsl_pwned').
    assert not Path("/tmp/taskdsl_pwned").exists()


def _class_representatives():
    seen = {}
    for path in FILES:
        cls, _ = header(path)
        if path.stem not in KNOWN_BUGS:
            seen.setdefault(cls, path)
    return sorted(seen.items())


@pytest.mark.parametrize("cls,path", _class_representatives(), ids=lambda v: v if isinstance(v, str) else v.stem)
def test_command_line_exit_status_per_class(cls, path, tmp_path):
    out = tmp_path / "out"
    result = subprocess.run(
        [sys.executable, "-m", "taskdsl", "compile", str(path), "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2, result.stderr
    assert_located(path, result.stderr, header(path)[1])
    assert not out.exists()


# -- generated cases -------------------------------------------------------------------------
GIGANTIC_MB = 20


def test_gigantic_file_is_refused_quickly(tmp_path):
    path = tmp_path / "gigantic.yaml"
    with path.open("w") as f:
        f.write("taskdsl: 1\nname: gigantic\ntasks:\n  - {name: a, type: joint_position, target: 0}\nbogus: [")
        chunk = "0, " * 100_000
        while f.tell() < GIGANTIC_MB * 1_000_000:
            f.write(chunk)
        f.write("0]\n")
    assert path.stat().st_size >= GIGANTIC_MB * 1_000_000
    assert_validate_refuses(path, "-")


def test_utf16_file_is_refused(tmp_path):
    path = tmp_path / "utf16.yaml"
    path.write_bytes("taskdsl: 1\nname: t\ntasks:\n  - {name: a, type: joint_position, target: 0}\n".encode("utf-16"))
    assert_validate_refuses(path, "not UTF-8")


def test_overlong_spec_name_is_a_located_error(tmp_path):
    path = tmp_path / "long_name.yaml"
    path.write_text(f"taskdsl: 1\nname: {'a' * 300}\ntasks:\n  - {{name: a, type: joint_position, target: 0}}\n")
    out = tmp_path / "out"
    result = subprocess.run(
        [sys.executable, "-m", "taskdsl", "compile", str(path), "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert "Traceback" not in result.stderr
    assert result.returncode == 2
    assert not out.exists()
