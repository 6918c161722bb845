"""Tables as CSV files (reports of evaluation, exploration and the multi-view study)."""

from __future__ import annotations

import csv
from pathlib import Path

from cablekit.io.images import atomic_path


def write_csv(path: Path, rows: list[dict]) -> None:
    """Write dict rows as CSV (atomically); the columns are every key, in first-seen order.

    An empty ``rows`` writes an empty file.
    """
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    with atomic_path(Path(path)) as tmp, open(tmp, "w", newline="") as fh:
        if columns:
            writer = csv.DictWriter(fh, fieldnames=columns)
            writer.writeheader()
            writer.writerows(rows)


def remove_own_csv(path: Path, columns: tuple[str, ...] | list[str]) -> None:
    """Delete ``path`` (an earlier run's table) only when its header is ``columns``: a file
    that another tool or the user wrote there stays."""
    try:
        with open(path, newline="") as fh:
            header = fh.readline().strip()
    except OSError:
        return
    if header == ",".join(columns):
        Path(path).unlink()
