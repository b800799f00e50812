"""A studio served on 127.0.0.1 from a background thread, around a copy of the Table II spec
(the editor saves into the copy, never into specs/)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

pytest.importorskip("starlette", reason="taskdsl studio needs the 'studio' extra (pip install -e '.[studio]')")
pytest.importorskip("uvicorn", reason="taskdsl studio needs the 'studio' extra (pip install -e '.[studio]')")

from taskdsl.studio.security import new_token  # noqa: E402
from taskdsl.studio.server import Studio, serving_in_thread  # noqa: E402

SPECS = Path(__file__).resolve().parents[2] / "specs"


def make_studio(folder: Path, *, paused: bool = False) -> Studio:
    from taskdsl.model import load_robot
    from taskdsl.studio.editor import SpecEditor
    from taskdsl.studio.session import LiveSession

    spec_path = folder / "table2.yaml"
    shutil.copy(SPECS / "table2_point_to_point.yaml", spec_path)
    editor = SpecEditor(str(spec_path), build_root=folder / "builds")
    spec, controller = editor.load()
    robot = load_robot(spec.robot, spec.base_dir)
    session = LiveSession(spec, robot, controller, playing=not paused)
    return Studio(session=session, editor=editor, robot=robot)


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """(studio, url, token) of a running studio; the simulation plays."""
    folder = tmp_path_factory.mktemp("studio")
    studio = make_studio(folder)
    studio.session.start()
    token = new_token()
    try:
        with serving_in_thread(studio, token) as url:
            yield studio, url, token
    finally:
        studio.session.close()
