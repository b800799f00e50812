"""Robot files from the installed description packages (the optional extra ``robots``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from taskdsl.model.robot_files import share_folders


@pytest.fixture(scope="session")
def share() -> Path:
    """The example-robot-data wheel's share folder (holds ``example-robot-data/robots/...``)."""
    folders = share_folders()
    if not folders:
        pytest.skip("example-robot-data is not installed (pip install -e '.[robots]')")
    return folders[0]


@pytest.fixture(scope="session")
def robots_dir(share: Path) -> Path:
    return share / "example-robot-data" / "robots"
