"""Fixtures of the spec tests."""

from __future__ import annotations

import pytest
from spec_fixtures import MINIMAL


@pytest.fixture
def minimal_text() -> str:
    return MINIMAL
