"""``taskdsl sim``: the command line of the simulation runner."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from taskdsl.errors import SimulationError
from taskdsl.sim.cli import add_sim_parser, main

SPECS = Path(__file__).resolve().parents[2] / "specs"


def test_parser_options():
    parser = argparse.ArgumentParser(prog="taskdsl")
    add_sim_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["sim", "x.yaml", "--duration", "2", "--out", "o", "--plot", "--video", "--viewer"])
    assert (args.spec, args.duration, args.out, args.plot, args.video, args.viewer) == (
        "x.yaml",
        2.0,
        "o",
        True,
        True,
        True,
    )
    assert callable(args.func)


def test_sim_command_writes_log_plots_and_summary(tmp_path, capsys):
    out = tmp_path / "run"
    status = main(
        [str(SPECS / "table2_point_to_point.yaml"), "--duration", "0.4", "--out", str(out), "--plot", "--no-progress"]
    )
    captured = capsys.readouterr()
    assert status == 0
    assert captured.out.startswith("table2_point_to_point: 0.400 s simulated (completed)")
    for piece in ("contact_force", "keep_orientation", "reach", "posture", "static torque K(q_v - q) [Nm]", "wrote "):
        assert piece in captured.out
    for name in (
        "log.npz",
        "log.csv",
        "scene.xml",
        "tasks.png",
        "joints.png",
        "wrench.png",
        "controller/manifest.json",
    ):
        assert (out / name).exists(), name


def test_sim_command_progress_bar_on_stderr(tmp_path, capsys):
    status = main([str(SPECS / "table3_cup_holding.yaml"), "--duration", "0.2", "--out", str(tmp_path)])
    captured = capsys.readouterr()
    assert status == 0
    assert "sim [" in captured.err and "100.0%" in captured.err
    assert "sim [" not in captured.out


def test_bad_scene_is_a_located_error(tmp_path, capsys):
    text = (SPECS / "table3_cup_holding.yaml").read_text().replace("body: link7", "body: hand")
    spec = tmp_path / "bad.yaml"
    spec.write_text(text)
    line = next(i for i, row in enumerate(text.splitlines(), 1) if "body: hand" in row)
    status = main([str(spec), "--out", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err
    assert status == 2
    assert f"bad.yaml:{line}:" in err and "unknown disturbance body 'hand'; available: base_link, link1" in err


def test_viewer_without_display_is_a_clear_error(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    status = main(
        [
            str(SPECS / "table3_cup_holding.yaml"),
            "--duration",
            "0.1",
            "--out",
            str(tmp_path),
            "--viewer",
            "--no-progress",
        ]
    )
    assert status == SimulationError.exit_code  # cannot run as asked (not a spec error)
    assert "--viewer needs a display" in capsys.readouterr().err


@pytest.mark.parametrize("spec", sorted(p.name for p in SPECS.glob("*.yaml")))
def test_every_shipped_spec_starts(spec, tmp_path, capsys):
    """Every spec in specs/ compiles and simulates (a short stretch; the experiment tests run
    the Table II/III and Fig. 5 specs in full)."""
    status = main([str(SPECS / spec), "--duration", "0.1", "--out", str(tmp_path), "--no-progress"])
    assert status == 0, capsys.readouterr().err
