"""Compare two output trees of the same cablekit runs (before / after a refactor).

Usage: ``python tools/compare_outputs.py BEFORE AFTER``. Every ``.csv``, ``.json``,
``.md``, ``.npz`` and mask ``.png`` under BEFORE must exist under AFTER and be
byte-identical, or equal once what legitimately differs between two runs is
dropped: timings (``seconds`` columns and keys, ``timings``, Table VI rows),
versions, dates, the command line and absolute paths. Prints how each file
compared and exits 1 when one differs.

The refactor of issue 15 was checked with the same tiny runs on both trees
(``ROOT`` = /work/main before, the branch after; ``OUT`` = a scratch folder)::

    cablekit simulate dataset --out OUT/ds --validation 2 --test 2 --seed 3 \
        --width 160 --height 90 --frames-per-period 4 --flow-every 0
    cablekit evaluate OUT/ds --out OUT/ev --flow dis --jobs 1 --quiet
    cablekit explore --out OUT/ex --cables 2 --grasps 3 --width 160 --height 90 \
        --frames-per-period 4 --seed 1
    cablekit reconstruct study --out OUT/rc --views 2,5 --trajectories linear,circular \
        --no-figures
"""

from __future__ import annotations

import csv
import io
import json
import sys
from pathlib import Path

#: JSON keys that differ between two identical runs.
VOLATILE_KEYS = {"seconds", "versions", "dataset", "command", "table_vi", "report_dir", "timings"}
#: Markdown lines that differ between two identical runs (run details, Table VI rows).
VOLATILE_LINES = (
    "- command", "- date", "- dataset", "- versions", "- seconds", "| stage", "| reading",
    "| pipeline",
)  # fmt: skip
SUFFIXES = (".csv", ".json", ".md", ".npz", ".png")


def without_volatile(obj, roots: tuple[str, str]):
    """A JSON value without :data:`VOLATILE_KEYS`, the two output roots replaced by ROOT."""
    if isinstance(obj, dict):
        return {k: without_volatile(v, roots) for k, v in obj.items() if k not in VOLATILE_KEYS}
    if isinstance(obj, list):
        return [without_volatile(v, roots) for v in obj]
    if isinstance(obj, str):
        return obj.replace(roots[0], "ROOT").replace(roots[1], "ROOT")
    return obj


def csv_rows(path: Path) -> list[dict]:
    """The rows of a CSV file without its ``seconds`` column."""
    rows = csv.DictReader(io.StringIO(path.read_text()))
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


def md_lines(path: Path) -> list[str]:
    return [line for line in path.read_text().splitlines() if not line.startswith(VOLATILE_LINES)]


def how_equal(before: Path, after: Path, roots: tuple[str, str]) -> str | None:
    """How two files are equal ("bytes", "csv", "json", "markdown"), or None."""
    if before.read_bytes() == after.read_bytes():
        return "bytes"
    if before.suffix == ".csv" and csv_rows(before) == csv_rows(after):
        return "csv without seconds"
    if before.suffix == ".json":
        a, b = json.loads(before.read_text()), json.loads(after.read_text())
        if without_volatile(a, roots) == without_volatile(b, roots):
            return "json without timings, versions, paths"
    if before.suffix == ".md" and md_lines(before) == md_lines(after):
        return "markdown without run details and runtimes"
    return None


def main(argv: list[str]) -> int:
    before, after = Path(argv[0]), Path(argv[1])
    roots = (str(before), str(after))
    same = differ = 0
    for path in sorted(p for p in before.rglob("*") if p.is_file()):
        rel = path.relative_to(before)
        if path.suffix not in SUFFIXES or (path.suffix == ".png" and "mask" not in path.name):
            continue
        other = after / rel
        kind = how_equal(path, other, roots) if other.is_file() else None
        if kind is None:
            print(f"DIFFERS: {rel}")
            differ += 1
        else:
            same += 1
            if kind != "bytes" or len(rel.parts) <= 3:
                print(f"same ({kind}): {rel}")
    print(f"{same} files equal, {differ} differ")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
