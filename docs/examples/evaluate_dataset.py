"""Evaluate MSeg and MCor on a CMCor-layout dataset and read the tables from Python.

Usage::

    python docs/examples/evaluate_dataset.py DATASET OUT

DATASET holds ``motion_correlation_buffers/`` and the validation / test
annotations (``cablekit simulate dataset`` writes one). Thresholds are searched
on validation (Table III) and the test split is scored with them (Table IV);
``OUT`` gets ``report.md``, ``table_iv.csv`` and the rest, as with
``cablekit evaluate``. A second run reuses the cached segmentations.
"""

import csv
import sys
from pathlib import Path

from cablekit.evaluate import EvaluationOptions, run_evaluation


def main(dataset: str, out: str) -> None:
    options = EvaluationOptions(methods=("mseg", "mcor"), betas=(0.4,), panels=0, progress=False)
    report = run_evaluation(Path(dataset), Path(out), options)
    for row in report.table_iv:
        m = row.metrics
        print(f"{row.label:<10} beta {row.beta}: R {m.recall:.3f} P {m.precision:.3f} F {m.f_beta:.3f}")
    with open(Path(out) / "table_iv.csv") as fh:  # the same numbers, for other tools
        print(f"table_iv.csv: {sum(1 for _ in csv.DictReader(fh))} rows")


if __name__ == "__main__":
    main(*sys.argv[1:3])
