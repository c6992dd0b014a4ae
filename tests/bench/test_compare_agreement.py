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


def _stage2(cell, n, spread):
    import h5py
    import numpy as np

    with h5py.File(cell / "stage2.hdf5", "w") as f:
        for k in range(n):
            eef = np.repeat(np.eye(4)[None], 30, axis=0)
            eef[:, 0, 3] = np.linspace(0.001, 0.301, 30)  # 16 voxels of 2 cm along x
            eef[:, 1, 3] = 0.005 + spread * k  # parallel lines `spread` apart, off voxel edges
            g = f.create_group(f"data/demo_{k}")
            g.attrs["attempt"] = k
            g["datagen_info/eef_pose"] = eef


def test_markdown_row_has_rates_margin_stage1_and_diversity_on_equal_counts(tmp_path):
    rows = {"hg_paper": {"rate": 0.8, "attempts": 100, "successes": 80, "stage1_successes": 50, "stage1_attempts": 60},
            "mg_paper": {"rate": 0.5, "attempts": 100, "successes": 4}}
    for name, spread in (("hg_paper", 0.02), ("mg_paper", 0.01)):
        (tmp_path / "t" / name).mkdir(parents=True)
        _stage2(tmp_path / "t" / name, 60 if name == "hg_paper" else 4, spread)
    row = compare.markdown_row("t", rows, tmp_path, None)
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[:5] == ["t", "80.0 ± 4.0 %", "50.0 ± 5.0 %", "+30.0 (6.4): **HybridGen ahead**", "50/60"]
    # diversity on 4 demos per row (the smaller row): parallel lines 2 cm / 1 cm apart, mean pairwise 3.33 / 1.67 cm
    hg_div, mg_div = (float(x.split(" ± ")[0]) for x in cells[5].split(" vs "))
    assert (hg_div, mg_div) == (0.033, 0.017)
    hg_vox, mg_vox = (float(x.split(" ± ")[0]) for x in cells[6].split(" vs "))
    assert (hg_vox, mg_vox) == (16.0, 8.0)  # 2 cm lines each own their voxels; 1 cm lines share them in pairs


def test_margin_line_names_the_row_ahead_not_a_method():
    from bench.compare import margin_line

    a, b = {"rate": 0.97, "attempts": 100}, {"rate": 0.85, "attempts": 100}
    assert margin_line("mg_snap", "mg_paper", a, b).endswith("+12.0 points (se 4.0): mg_snap ahead")
    assert margin_line("mg_paper", "mg_snap", b, a).endswith("-12.0 points (se 4.0): mg_snap ahead")
    assert margin_line("x", "y", a, {"rate": 0.93, "attempts": 100}).endswith("tie (< 2 se)")
