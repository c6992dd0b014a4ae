"""Fixtures: small raw-MuJoCo scenes for the planner tests; bench/ importable for its segment fixtures."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from planning_helpers import build_scene

from hybridgen.planning import PlanningScene

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:  # bench.planner_fixtures / bench.rekep_baseline serve bench/planner.py and these tests
    sys.path.append(str(REPO))


@pytest.fixture()
def box_scene() -> PlanningScene:
    return build_scene()


@pytest.fixture()
def rod_scene() -> PlanningScene:
    return build_scene(held=True)
