"""Fixtures: small raw-MuJoCo scenes for the planner tests (bench/ is importable: tests/conftest.py)."""

from __future__ import annotations

import pytest
from planning_helpers import build_scene

from hybridgen.planning import PlanningScene


@pytest.fixture()
def box_scene() -> PlanningScene:
    return build_scene()


@pytest.fixture()
def rod_scene() -> PlanningScene:
    return build_scene(held=True)
