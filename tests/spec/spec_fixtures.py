"""Paths and small texts shared by the spec tests (imported by name; pytest puts this folder on sys.path)."""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SPECS_DIR = REPO / "specs"
SHIPPED_SPECS = sorted(SPECS_DIR.glob("*.yaml"))

MINIMAL = """\
taskdsl: 1
name: minimal
tasks:
  - {name: posture, type: joint_position, target: 0}
"""
