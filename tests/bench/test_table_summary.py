"""bench/table_summary.py: the README's whole-table rows give the bench's own mean and hardest-variant line."""

from __future__ import annotations

import numpy as np

from bench.table_summary import summary, table_rows

TABLE = """
| variant | HybridGen (paper) | MimicGen (paper) | margin (se) |
|---|---|---|---|
| square_d0 | 90.0 ± 3.0 % | 80.0 ± 4.0 % | +10.0 (5.0): tie |
| square_d1 | 70.0 ± 4.6 % (abc1234) | 60.0 ± 4.9 % | +10.0 (6.7): tie |
| threading_d0 | 100.0 ± 0.0 % | 50.0 ± 5.0 % | +50.0 (5.0): **HybridGen ahead** |
| square_d0 | 10.0 ± 3.0 % | 10.0 ± 3.0 % | a later table of the same variant is ignored |
"""


def test_rows_are_read_once_per_variant_with_a_commit_mark():
    rows = table_rows(TABLE)
    assert rows == {"square_d0": (0.9, 0.8), "square_d1": (0.7, 0.6), "threading_d0": (1.0, 0.5)}


def test_summary_is_the_mean_and_the_hardest_variant_of_each_family():
    lines, result = summary(table_rows(TABLE), attempts=100)
    se = np.sqrt(0.9 * 0.1 / 100 + 0.7 * 0.3 / 100 + 0.0) / 3
    assert f"{100 * se:4.1f}" in lines[0]
    # hardest: square_d1 (the highest-numbered square variant) and threading_d0
    assert result == "RESULT mean_hybridgen=0.867 mean_mimicgen=0.633 hardest_hybridgen=0.850 hardest_mimicgen=0.550"
