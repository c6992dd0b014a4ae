"""Scene draws: fixtures stay uniform over their range, as in MimicGen's variants; separation always holds."""

from __future__ import annotations

import numpy as np
import pytest

from hybridgen.sim import make_env


@pytest.fixture(scope="module")
def square_d1():
    env = make_env("square_d1")
    yield env
    env.close()


def test_the_peg_stays_uniform_while_the_nut_is_redrawn(square_d1) -> None:
    rng = np.random.default_rng(0)
    draws = [square_d1._draw_scene(rng) for _ in range(4000)]
    peg_x = np.array([f["square_peg"][0] for _, f in draws])
    gaps = [np.hypot(*(np.array(m["square_nut"][:2]) - f["square_peg"][:2])) for m, f in draws]
    assert min(gaps) >= 0.15
    quarters = np.histogram(peg_x, bins=4, range=(-0.1, 0.3))[0] / len(peg_x)
    # uniform: 0.25 each (se 0.007); re-drawing the peg with the nut put 0.33 in the last quarter
    assert np.abs(quarters - 0.25).max() < 0.03, quarters


def test_a_first_draw_that_is_separated_is_kept(square_d1) -> None:
    task = square_d1.task
    for seed in range(50):
        rng, ref = np.random.default_rng(seed), np.random.default_rng(seed)
        movable = {n: p.sample(ref) for n, p in task.movable.items()}
        fixtures = {n: p.sample(ref) for n, p in task.fixtures.items()}
        if square_d1._separated(movable, fixtures):
            got_m, got_f = square_d1._draw_scene(rng)
            assert got_m == movable and got_f == fixtures
