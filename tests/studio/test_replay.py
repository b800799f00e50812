"""``taskdsl studio --replay``: a short `taskdsl sim` run loaded, scrubbed over HTTP and in the browser."""

from __future__ import annotations

import json
import shutil
import urllib.request

import numpy as np
import pytest

from taskdsl import cli
from taskdsl.studio.replay import Replay
from taskdsl.studio.security import new_token
from taskdsl.studio.server import Studio, serving_in_thread

from .conftest import SPECS


@pytest.fixture(scope="module")
def sim_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("replay") / "run"
    assert (
        cli.main(
            ["sim", str(SPECS / "table2_point_to_point.yaml"), "--duration", "0.4", "--out", str(out), "--no-progress"]
        )
        == 0
    )
    return out


def test_replay_poses_the_scene_at_the_logged_joints(sim_folder):
    replay = Replay(sim_folder)
    info = replay.describe()
    assert set(info["series"]["tasks"]) == {"contact_force", "keep_orientation", "reach", "posture"}
    assert info["duration"] == pytest.approx(0.398, abs=0.003)
    early, late = replay.frame(0.0), replay.frame(0.3)
    assert early["row"] == 0 and late["t"] == pytest.approx(0.3, abs=0.002)
    assert late["q"] == pytest.approx(replay.log["q"][late["row"]].tolist())
    assert np.abs(np.subtract(early["poses"], late["poses"])).max() > 1e-3  # the arm moved between them
    assert replay.frame(99.0)["row"] == len(replay.log) - 1  # clamped


def test_replay_page_scrubs(sim_folder):
    sync_api = pytest.importorskip("playwright.sync_api", reason="the browser tests need Playwright")
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("no chromium on PATH (Debian: apt-get install -y chromium)")
    token = new_token()
    with serving_in_thread(Studio(replay=Replay(sim_folder)), token) as url:
        request = urllib.request.Request(url.split("/?")[0] + "/api/replay?t=0.2", headers={"X-Studio-Token": token})
        with urllib.request.urlopen(request, timeout=10) as response:
            assert json.loads(response.read())["t"] == pytest.approx(0.2, abs=0.002)
        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium)
            page = browser.new_page(bypass_csp=True)  # Playwright evaluates strings
            page.goto(url)
            page.wait_for_function("window.studioStats && window.studioStats.last", timeout=20000)
            assert page.locator("#editor-box").is_hidden() and page.locator("#timeline").is_visible()
            page.locator("#timeline").fill("0.3")
            page.wait_for_function("Math.abs(window.studioStats.last.t - 0.3) < 0.003", timeout=10000)
            assert page.locator("#replay-time").inner_text().startswith("0.30")
            browser.close()
