"""bench/compare.py's per-seed agreement between two cells' attempt logs."""

from __future__ import annotations

import json

from bench import compare


def _log(cell, results):
    cell.mkdir(parents=True)
    lines = [json.dumps({"attempt": i, "result": "success" if ok else "failure"}) for i, ok in enumerate(results)]
    (cell / "stage2.hdf5.attempts.jsonl").write_text("\n".join(lines) + "\n")


def test_agreement_counts_same_outcomes_on_shared_seeds(tmp_path):
    _log(tmp_path / "a", [True, True, False, False, True])
    _log(tmp_path / "b", [True, False, False, True])  # seed 4 not run here: not compared
    assert compare.agreement(tmp_path / "a", tmp_path / "b") == "; same outcome on 2 of 4 seeds (both failed 1)"
    assert compare.agreement(tmp_path / "a", tmp_path / "missing") == ""
