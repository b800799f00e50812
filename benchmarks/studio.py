"""taskdsl studio while it serves a page: real-time factor, the page's update rate, CPU.

Serves specs/table2_point_to_point.yaml (a copy) to headless chromium (Debian's, through
Playwright) and measures over WINDOW seconds each:
- playing: the simulation's real-time factor and its load (share of one core computing),
  the page's plot redraws per second, the page's main-thread CPU (Chrome's TaskDuration);
- paused (the idle page): the page's main-thread CPU;
once with the 3D view and once without (``?view=off``). The machine's load average is kept
with the figures: on a shared VM, other processes take the same cores.
Writes benchmarks/results/studio.json and prints it. Run: python benchmarks/studio.py
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
WINDOW = 10.0


def machine() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        name = next(line.split(":", 1)[1].strip() for line in out.splitlines() if line.startswith("Model name"))
    except (OSError, subprocess.CalledProcessError, StopIteration):
        name = platform.processor()
    return f"{name}, {os.cpu_count()} cores"


def measure_page(browser, url: str, studio) -> dict[str, object]:
    """Playing, then paused, for WINDOW s each: the page's rates and main-thread CPU."""
    page = browser.new_page(viewport={"width": 1500, "height": 900}, bypass_csp=True)  # Playwright evaluates strings
    page.goto(url)
    page.wait_for_function("window.studioStats && window.studioStats.frames > 5", timeout=30000)
    cdp = page.context.new_cdp_session(page)
    cdp.send("Performance.enable")

    def task_seconds() -> float:
        return {m["name"]: m["value"] for m in cdp.send("Performance.getMetrics")["metrics"]}["TaskDuration"]

    def sample() -> tuple[dict, int, int, float, float]:
        counts = page.evaluate("[studioStats.draws, studioStats.frames]")
        return dict(studio.session.stats.as_dict()), counts[0], counts[1], task_seconds(), time.perf_counter()

    if page.locator("#play").inner_text() == "play":
        page.click("#play")
    time.sleep(2.0)
    s0, draws0, frames0, cpu0, t0 = sample()
    time.sleep(WINDOW)
    s1, draws1, frames1, cpu1, t1 = sample()
    wall = t1 - t0
    playing = {
        "realtime_factor": (s1["sim_seconds"] - s0["sim_seconds"]) / wall,
        "simulation_core_share": s1["load"],
        "frames_received_per_s": (frames1 - frames0) / wall,
        "plot_redraws_per_s": (draws1 - draws0) / wall,
        "page_main_thread_cpu_share": (cpu1 - cpu0) / wall,
    }
    page.click("#play")  # pause: the idle page
    time.sleep(1.0)
    _, _, _, cpu0, t0 = sample()
    time.sleep(WINDOW)
    _, _, _, cpu1, t1 = sample()
    page.close()
    return {"playing": playing, "paused": {"page_main_thread_cpu_share": (cpu1 - cpu0) / (t1 - t0)}}


def main() -> None:
    from playwright.sync_api import sync_playwright

    from taskdsl.studio.security import new_token
    from taskdsl.studio.server import serving_in_thread
    from tests.studio.conftest import make_studio

    chromium = shutil.which("chromium")
    if chromium is None:
        sys.exit("no chromium on PATH (apt-get install -y chromium)")
    studio = make_studio(Path(tempfile.mkdtemp(prefix="taskdsl-studio-bench-")))
    studio.session.start()
    token = new_token()
    results: dict[str, object] = {"machine": machine(), "window_s": WINDOW, "spec": "table2_point_to_point"}
    results["load_average_before"] = os.getloadavg()
    with serving_in_thread(studio, token) as url, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium)
        for variant, query in (("page", ""), ("page_without_3d_view", "&view=off")):
            results[variant] = measure_page(browser, url + query, studio)
        browser.close()
    results["load_average_after"] = os.getloadavg()
    studio.session.close()
    out = ROOT / "benchmarks" / "results" / "studio.json"
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
