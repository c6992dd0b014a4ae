"""The whole table's summary line, recomputed from the README's rows (when its cells come from several runs).

``bench/compare.py --mode table`` prints the RESULT line itself only when all 38 cells sit in one OUT.
When the README's table was assembled from several runs, this reads its rows (HybridGen-paper and
MimicGen-paper rates, 100 attempts each) and applies the same ``mean_se`` and ``hardest`` as the bench:

    python bench/table_summary.py [README.md] [--attempts 100]

Last line: RESULT mean_hybridgen=<x> mean_mimicgen=<x> hardest_hybridgen=<x> hardest_mimicgen=<x>
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from compare import _fmt, hardest, mean_se  # noqa: E402

ROW = re.compile(r"^\| (\w+_d\d) \| ([\d.]+) ± [\d.]+ %(?: \(\w+\))? \| ([\d.]+) ± [\d.]+ % \|", re.M)


def table_rows(text: str) -> dict[str, tuple[float, float]]:
    """task -> (HybridGen-paper, MimicGen-paper) rate, from the first table row of each variant."""
    rows: dict[str, tuple[float, float]] = {}
    for m in ROW.finditer(text):
        rows.setdefault(m.group(1), (float(m.group(2)) / 100, float(m.group(3)) / 100))
    return rows


def summary(rows: dict[str, tuple[float, float]], attempts: int) -> tuple[list[str], str]:
    lines, kv = [], []
    tasks = list(rows)
    for label, subset in (("mean", tasks), ("hardest", hardest(tasks))):
        for i, short in enumerate(("hybridgen", "mimicgen")):
            m, se = mean_se([{"rate": rows[t][i], "attempts": attempts} for t in subset])
            lines.append(f"{label:<8} {short:<10} {_fmt(m, se)} over {len(subset)} variants")
            kv.append(f"{label}_{short}={m:.3f}")
    return lines, "RESULT " + " ".join(kv)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("readme", nargs="?", default=str(Path(__file__).parents[1] / "README.md"))
    p.add_argument("--attempts", type=int, default=100, help="stage-2 attempts per cell")
    a = p.parse_args(argv)
    rows = table_rows(Path(a.readme).read_text())
    if not rows:
        sys.exit(f"{a.readme}: no table rows like '| square_d0 | 92.0 ± 2.7 % | 88.0 ± 3.2 % |' found")
    lines, result = summary(rows, a.attempts)
    print(f"{len(rows)} variants read from {a.readme}")
    print("\n".join(lines))
    print(result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
