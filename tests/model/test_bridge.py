"""The bridge's build machinery: cache keys, missing compiler, races."""

from __future__ import annotations

from pathlib import Path

import pytest

from taskdsl import resources
from taskdsl.errors import ToolchainError
from taskdsl.model import bridge


def test_missing_compiler_says_what_to_install(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("TASKDSL_CACHE", str(tmp_path))
    monkeypatch.setattr(bridge.shutil, "which", lambda name: None)
    with pytest.raises(ToolchainError, match=r"apt-get install g\+\+"):
        bridge.ensure_bridge()
    assert list(tmp_path.iterdir()) == []


def test_cache_dir_from_environment(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("TASKDSL_CACHE", str(tmp_path))
    assert resources.cache_dir() == tmp_path
    monkeypatch.delenv("TASKDSL_CACHE")
    assert resources.cache_dir() == Path.home() / ".cache" / "taskdsl"


def test_bridge_key_is_stable() -> None:
    assert bridge.bridge_key() == bridge.bridge_key()
    assert len(bridge.bridge_key()) == 16


def test_build_once_keeps_the_winner_of_a_race(tmp_path: Path) -> None:
    final = tmp_path / "entry"

    def build_while_another_process_finishes(tmp: Path) -> None:
        (tmp / "out").write_text("mine")
        # The other process renames its complete copy into place before we do.
        other = tmp_path / "other"
        other.mkdir()
        (other / "out").write_text("theirs")
        other.rename(final)

    resources.build_once(final, build_while_another_process_finishes)
    assert (final / "out").read_text() == "theirs"
    assert [p.name for p in tmp_path.iterdir() if p.is_dir()] == ["entry"]  # our temporary copy is gone


def test_build_once_leaves_nothing_on_failure(tmp_path: Path) -> None:
    final = tmp_path / "entry"

    def failing(tmp: Path) -> None:
        (tmp / "half").write_text("x")
        raise ToolchainError("compiler crashed")

    with pytest.raises(ToolchainError):
        resources.build_once(final, failing)
    assert [p for p in tmp_path.iterdir() if p.is_dir()] == []


def test_bridge_is_cached(kin: object) -> None:
    """After the session fixture built it, the executable sits in the keyed cache folder."""
    if bridge.has_pinocchio_casadi():
        pytest.skip("pinocchio.casadi is available: the bridge is not used")
    exe = bridge.ensure_bridge()
    assert exe.parent.name == f"bridge-{bridge.bridge_key()}"
    assert exe.is_file()
