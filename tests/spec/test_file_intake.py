"""Reading the files a spec names: regular files only, read by bytes up to a limit.

Devices (``/dev/zero`` never ends, and its ``st_size`` is 0), FIFOs (a read waits for a
writer forever), directories and oversized files are refused with a located message that
says what the path is. The cases that hung or grew without bound before run in a child
process under a timeout, so that a regression fails instead of stalling the suite.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from taskdsl.errors import Location, SpecError
from taskdsl.files import check_user_file, problem_with, read_user_file
from taskdsl.model import load_robot
from taskdsl.model.robot import robot_diagnostics
from taskdsl.spec import load_spec
from taskdsl.spec.load import MAX_BYTES
from taskdsl.spec.types import RobotSpec

CHILD_TIMEOUT = 60  # s; each child takes about 1 s (the imports)
LOC = Location("specs/x.yaml", 3, 8)

_LOAD_SPEC = """
import sys
from taskdsl.errors import SpecError
from taskdsl.spec import load_spec
try:
    load_spec(sys.argv[1])
except SpecError as exc:
    print(exc)
    sys.exit(3)
"""

# A Spec built in Python (no CLI, no spec file) that names the file as its robot.
_BIND_SPEC = """
import sys
from taskdsl import pipeline
from taskdsl.errors import SpecError
from taskdsl.spec.types import RobotSpec, Spec
try:
    pipeline.bind(Spec(name="t", tasks=(), robot=RobotSpec(builtin=None, urdf=sys.argv[1])))
except SpecError as exc:
    print(exc)
    sys.exit(3)
"""


def _refusal_in_child(code: str, path: str | Path) -> str:
    """The SpecError message a child process gets for ``path`` (it must not hang or crash)."""
    result = subprocess.run(
        [sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=CHILD_TIMEOUT
    )
    assert result.returncode == 3, f"exit {result.returncode}: {result.stdout}{result.stderr}"
    assert "Traceback" not in result.stderr
    return result.stdout


@pytest.fixture
def fifo(tmp_path: Path) -> Path:
    path = tmp_path / "pipe.yaml"
    os.mkfifo(path)
    return path


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/urandom", "/dev/null"])
def test_spec_file_that_is_a_device_is_refused(device: str) -> None:
    if not os.path.exists(device):
        pytest.skip(f"no {device} here")
    message = _refusal_in_child(_LOAD_SPEC, device)
    assert message.startswith(f"{device}:1:1: cannot read spec file: it is a character device, not a regular file")


def test_spec_file_that_is_a_fifo_is_refused_without_waiting(fifo: Path) -> None:
    message = _refusal_in_child(_LOAD_SPEC, fifo)
    assert "is a FIFO (named pipe), not a regular file" in message


def test_cli_validate_refuses_a_device_without_traceback() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "taskdsl", "validate", "/dev/zero"],
        capture_output=True,
        text=True,
        timeout=CHILD_TIMEOUT,
    )
    assert result.returncode != 0
    assert "Traceback" not in result.stderr
    assert "/dev/zero:1:1: cannot read spec file: it is a character device" in result.stderr


def test_spec_file_that_is_a_directory_is_refused(tmp_path: Path) -> None:
    with pytest.raises(SpecError, match="cannot read spec file: it is a directory, not a regular file") as info:
        load_spec(tmp_path)
    assert info.value.diagnostics[0].location == Location(str(tmp_path), 1, 1)


def test_spec_file_limit_counts_bytes_read(tmp_path: Path, minimal_text: str) -> None:
    at_limit = tmp_path / "at_limit.yaml"
    at_limit.write_bytes(minimal_text.encode().ljust(MAX_BYTES, b" "))
    load_spec(at_limit)  # exactly MAX_BYTES: accepted
    over = tmp_path / "over.yaml"
    over.write_bytes(minimal_text.encode().ljust(MAX_BYTES + 1, b" "))
    with pytest.raises(SpecError, match=r"it has more than 1 MB; spec files of at most 1 MB are accepted"):
        load_spec(over)


def test_reader_stops_after_limit_plus_one_bytes() -> None:
    # /dev/zero would fill memory if read to its end; st_size (0) would let it through.
    with pytest.raises(SpecError, match="character device"):
        read_user_file("/dev/zero", what="robot file", limit=10, loc=LOC)


def test_oversized_regular_file_is_refused_from_its_size(tmp_path: Path) -> None:
    big = tmp_path / "big.stl"
    with big.open("wb") as f:  # sparse: no data written
        f.truncate(2_000_001)
    with pytest.raises(SpecError, match=r"it has 2000001 bytes; mesh files of at most 2 MB are accepted") as info:
        check_user_file(big, what="mesh file", limit=2_000_000, loc=LOC)
    assert str(info.value).startswith(f"specs/x.yaml:3:8: cannot read mesh file '{big}'")


# --- the robot file ---------------------------------------------------------------------------


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/null"])
def test_robot_file_that_is_a_device_is_refused_for_a_spec_built_in_python(device: str) -> None:
    message = _refusal_in_child(_BIND_SPEC, device)
    assert f"cannot read robot file '{device}': it is a character device, not a regular file" in message


def test_robot_file_that_is_a_fifo_is_refused_without_waiting(fifo: Path) -> None:
    message = _refusal_in_child(_BIND_SPEC, fifo)
    assert "is a FIFO (named pipe), not a regular file" in message


def test_robot_file_that_is_a_directory_says_so(tmp_path: Path) -> None:
    (tmp_path / "robot.urdf").mkdir()
    with pytest.raises(SpecError) as info:
        load_robot(RobotSpec(builtin=None, urdf="robot.urdf", loc=LOC), tmp_path)
    message = str(info.value)
    assert message.startswith(
        f"specs/x.yaml:3:8: cannot read robot file '{tmp_path / 'robot.urdf'}': it is a directory"
    )
    assert "not found" not in message


def test_empty_robot_file_says_so(tmp_path: Path) -> None:
    (tmp_path / "robot.urdf").write_text("\n")
    with pytest.raises(SpecError, match=r"robot file '.*robot\.urdf' is empty"):
        load_robot(RobotSpec(builtin=None, urdf="robot.urdf", loc=LOC), tmp_path)


def test_spec_check_names_what_the_robot_path_is(tmp_path: Path) -> None:
    (tmp_path / "robot.urdf").mkdir()
    (diag,) = robot_diagnostics(RobotSpec(builtin=None, urdf="robot.urdf"), str(tmp_path))
    assert "robot file 'robot.urdf' is a directory, not a regular file" in diag.message
    (diag,) = robot_diagnostics(RobotSpec(builtin=None, urdf="/dev/null"), str(tmp_path))
    assert "robot file '/dev/null' is a character device, not a regular file" in diag.message
    (diag,) = robot_diagnostics(RobotSpec(builtin=None, urdf="absent.urdf"), str(tmp_path))
    assert "robot file 'absent.urdf' not found" in diag.message


def test_problem_with_a_regular_file_is_none(tmp_path: Path) -> None:
    (tmp_path / "a.urdf").write_text("<robot/>")
    assert problem_with(tmp_path / "a.urdf") is None
