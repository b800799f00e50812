"""Assembles a studio (session, editor or replay) and serves it until it is stopped."""

from __future__ import annotations

import os
import sys
import webbrowser
from typing import TextIO

from taskdsl.studio.security import new_token
from taskdsl.studio.server import Studio, bind_loopback, make_server, url_of


def _has_display() -> bool:
    return sys.platform in ("darwin", "win32") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def load_studio(spec: str | None, replay: str | None, *, paused: bool = False) -> Studio:
    """The live studio of a spec file, or the replay of a simulation folder.

    Raises:
        SpecError: the spec does not validate; TaskdslError: not a simulation folder, or
            the build failed.
    """
    if replay is not None:
        from taskdsl.studio.replay import Replay

        return Studio(replay=Replay(replay))
    from taskdsl.model import load_robot
    from taskdsl.studio.editor import SpecEditor
    from taskdsl.studio.session import LiveSession

    editor = SpecEditor(str(spec))
    loaded, controller = editor.load()
    robot = load_robot(loaded.robot, loaded.base_dir)
    session = LiveSession(loaded, robot, controller, playing=not paused)
    return Studio(session=session, editor=editor, robot=robot)


def open_studio(*, spec: str | None, replay: str | None, port: int, browser: bool, paused: bool, out: TextIO) -> int:
    """Loads the studio, binds 127.0.0.1:port, prints the URL, serves until Ctrl-C."""
    sock = bind_loopback(port)  # a taken port fails before the spec is compiled
    try:
        studio = load_studio(spec, replay, paused=paused)
    except BaseException:
        sock.close()
        raise
    token = new_token()
    bound = sock.getsockname()[1]
    url = url_of(bound, token)
    print(f"studio: {url}", file=out, flush=True)
    if browser and _has_display():
        webbrowser.open(url)
    elif browser:  # a text-mode browser would take over the terminal
        print(
            f"taskdsl: no display here: open the URL in a browser on your machine after "
            f"ssh -L {bound}:127.0.0.1:{bound} <this host>",
            file=sys.stderr,
        )
    if studio.session is not None:
        studio.session.start()
    try:
        make_server(studio, token, sock).run(sockets=[sock])
    finally:
        if studio.session is not None:
            studio.session.close()
        sock.close()
    return 0
