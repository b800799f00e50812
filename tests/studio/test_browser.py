"""The page in a real browser: Debian's headless chromium driven by Playwright.

Checked from the server's state, not from the page: a slider moves the simulated target,
an edit with an error shows `taskdsl validate`'s located message, a valid save swaps the
controller. Screenshots go to the test's tmp folder (or $TASKDSL_ARTEFACTS when set).
"""

from __future__ import annotations

import json
import os
import shutil
import time
import urllib.request
from pathlib import Path

import pytest

from taskdsl import cli

sync_api = pytest.importorskip("playwright.sync_api", reason="the browser tests need Playwright (the 'studio' extra)")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="no chromium on PATH (Debian: apt-get install -y chromium; .ci/run installs it as root)"
)


def state(url: str, token: str) -> dict:
    request = urllib.request.Request(url.split("/?token=")[0] + "/api/state", headers={"X-Studio-Token": token})
    with urllib.request.urlopen(request, timeout=10) as response:
        return json.loads(response.read())


def wait_for(condition, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


@pytest.fixture(scope="module")
def page(served, tmp_path_factory):
    _, url, _ = served
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=CHROMIUM, args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
        )
        page = browser.new_page(
            viewport={"width": 1500, "height": 900}, bypass_csp=True
        )  # Playwright evaluates strings
        errors: list[str] = []
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.goto(url)
        page.wait_for_function("window.studioStats && window.studioStats.frames > 5", timeout=20000)
        page.errors = errors  # type: ignore[attr-defined]
        yield page
        browser.close()


def artefact_dir(tmp_path: Path) -> Path:
    root = os.environ.get("TASKDSL_ARTEFACTS")
    folder = Path(root) if root else tmp_path
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def test_page_loads_and_shows_every_task(page, served, tmp_path):
    studio, _, _ = served
    for name in studio.session._run.controller.task_names:
        assert page.locator(f"#plot-{name} h4").inner_text().startswith(name)
    assert page.locator("#plot-slacks").count() == 1 and page.locator("#plot-joints").count() == 1
    assert page.locator('.control[data-name="reach.target"] input[type=range]').count() == 3
    assert "[m]" in page.locator('.control[data-name="reach.target"] .name').inner_text()
    draws = page.evaluate("window.studioStats.draws")
    time.sleep(1.0)
    assert page.evaluate("window.studioStats.draws") > draws  # the plots move (the rate: benchmarks/studio.py)
    shot = artefact_dir(tmp_path) / "studio.png"
    page.screenshot(path=str(shot))
    from PIL import Image

    view = Image.open(shot).convert("RGB").crop((0, 40, 440, 860))  # the 3D view's pane
    assert len(view.getcolors(1 << 20) or []) > 20, "the 3D view drew nothing but the background"
    assert not page.errors


def test_slider_moves_the_target_in_the_simulation(page, served):
    _, url, token = served
    # The target's y (x stays at the wall, where the force task of priority 1 holds the tool).
    before = state(url, token)["frame"]["tasks"]["reach"][0][1]
    slider = page.locator('.control[data-name="reach.target"] input[type=range]').nth(1)
    slider.fill("0.4")
    after = wait_for(
        lambda: (s := state(url, token))["parameters"]["reach.min"][1] == [0.4] and s, 5, "the parameter to change"
    )
    assert after["parameters"]["reach.max"][1] == [0.4]
    # The controller's bound, from its step output: in the frame after the change (the change is
    # applied between two chunks of the simulation, so the latest frame may still be the one before).
    wait_for(lambda: state(url, token)["frame"]["tasks"]["reach"][1][1] == 0.4, 5, "the bound in a frame")
    # The arm follows: the tool's y moves towards 0.4 m.
    wait_for(lambda: state(url, token)["frame"]["tasks"]["reach"][0][1] > before + 0.05, 10, "the tool to move")


def test_edit_with_an_error_shows_validate_s_located_message(page, served, tmp_path, capsys):
    studio, _, _ = served
    text = studio.editor.read().replace("type: joint_position", "type: joint_positon")
    page.evaluate("text => window.studioEditor.setValue(text)", text)
    shown = wait_for(lambda: (t := page.locator("#errors").inner_text()) and "positon" in t and t, 15, "the error")
    # The same text through `taskdsl validate`, from a file of the same path.
    copy = Path(studio.editor.path)
    original = copy.read_text()
    copy.write_text(text)
    try:
        capsys.readouterr()
        assert cli.main(["validate", studio.editor.path]) == 2
        expected = capsys.readouterr().err.strip()
    finally:
        copy.write_text(original)
    assert shown.strip() == expected and f"{studio.editor.path}:" in expected
    assert page.locator(".CodeMirror-lint-marker-error").count() >= 1  # at its line in the gutter


def test_valid_edit_hot_swaps_the_controller(page, served, tmp_path):
    studio, url, token = served
    before = state(url, token)
    text = studio.editor.read().replace("target: 0, gain: 0.3", "target: 0, gain: 0.5")
    assert text != studio.editor.read()
    page.evaluate("text => window.studioEditor.setValue(text)", text)
    page.click("#save")
    page.wait_for_function("document.getElementById('save-result').textContent.startsWith('swapped')", timeout=90000)
    after = state(url, token)
    assert after["swaps"] == before["swaps"] + 1 and after["digest"] != before["digest"]
    assert after["parameters"]["posture.gain"][0][0] == 0.5
    assert after["t"] >= before["t"] and after["playing"]  # the run went on: no restart
    assert Path(studio.editor.path).read_text() == text
    t0 = after["t"]
    wait_for(lambda: state(url, token)["t"] > t0 + 0.2, 5, "the simulation to go on with the new controller")
    page.screenshot(path=str(artefact_dir(tmp_path) / "studio_swapped.png"))
    assert not page.errors


def test_page_runs_under_its_content_security_policy(page, served):
    """Without Playwright's CSP bypass: the page's own scripts need no eval and nothing from elsewhere."""
    _, url, _ = served
    strict = page.context.browser.new_page()
    blocked: list[str] = []
    strict.on("console", lambda m: blocked.append(m.text) if "Content Security Policy" in m.text else None)
    strict.on("pageerror", lambda exc: blocked.append(str(exc)))
    strict.goto(url)
    sync_api.expect(strict.locator("#clock")).not_to_have_text("t = 0.000 s", timeout=20000)
    sync_api.expect(strict.locator(".CodeMirror")).to_have_count(1)
    strict.close()
    assert not blocked
