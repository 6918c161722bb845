"""Write the performance section of ``docs/results.md`` from the benchmarks' ``--json`` files.

Every ``*.json`` file in RESULTS (written by ``bench_X.py --json FILE``) holds a
benchmark's headline rows, its command and the machine it ran on. This script
puts them into one table (area, figure, absolute value, the ratio measured in
the same run, the target, the verdict, the command), with rows for the figures
that have no benchmark yet, and replaces ONLY the text between
``<!-- performance:start -->`` and ``<!-- performance:end -->`` in the document
(re-read just before writing, so the other sections may change meanwhile). A
missing document is created with a ``# Results`` title and the markers.

    .venv/bin/python benchmarks/write_results.py bench_out/performance [--doc docs/results.md]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

START, END = "<!-- performance:start -->", "<!-- performance:end -->"

#: The table's row groups, in order.
AREAS = (
    "correlation",
    "pipeline, ROI",
    "pipeline, full frame",
    "flow",
    "mask",
    "multi-view",
    "simulation",
    "grasp",
    "bags",
    "evaluation",
    "instances",
    "online latency",
    "start-up",
)

#: DESIGN.md's figures that no benchmark measures yet: (figure, target).
PENDING = {
}


#: Figures that ``make bench`` leaves out: (figure, why).
NOT_RUN = {
    "evaluation": (
        "the evaluation protocol on a simulated dataset (Tables III/IV, threshold search)",
        "hours in full mode: `python benchmarks/bench_evaluate.py --out DIR`",
    ),
}


class ResultsError(Exception):
    """A results file that cannot be read."""


def read_results(folder: Path) -> list[dict]:
    """The benchmark documents of ``folder/*.json``, sorted by name."""
    docs = []
    for path in sorted(folder.glob("*.json")):
        try:
            doc = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise ResultsError(f"{path}: not a benchmark results file ({exc})") from exc
        missing = {"rows", "command", "machine"} - set(doc if isinstance(doc, dict) else ())
        if missing:
            raise ResultsError(f"{path}: not a benchmark results file (no {', '.join(missing)})")
        docs.append(doc)
    return docs


def _cell(value: object) -> str:
    return str(value).replace("|", "\\|").replace("\n", " ")


def table_rows(docs: list[dict]) -> list[list[str]]:
    """One row per headline figure, grouped by :data:`AREAS`; placeholders for the rest."""
    by_area: dict[str, list[list[str]]] = {area: [] for area in AREAS}
    for doc in docs:
        quick = " (quick)" if doc.get("quick") else ""
        for row in doc["rows"]:
            ratio = row.get("ratio")
            ratio_text = "–" if ratio is None else f"{ratio:.2f}x {row.get('reference', '')}"
            verdict = row.get("verdict", "no target")
            cells = [row["area"], row["figure"] + quick, row["value"], ratio_text.strip(),
                     row.get("target", "none set"), f"**{verdict}**" if verdict != "no target"
                     else verdict, f"`{doc['command']}`"]  # fmt: skip
            by_area.setdefault(row["area"], []).append([_cell(c) for c in cells])
    rows = []
    for area, area_rows in by_area.items():
        if area_rows:
            rows += area_rows
        elif area in PENDING:
            figure, target = PENDING[area]
            rows.append([area, figure, "not implemented yet", "–", target, "–", "–"])
        elif area in NOT_RUN:
            figure, why = NOT_RUN[area]
            rows.append([area, figure, f"not run by `make bench` ({why})", "–", "–", "–", "–"])
        else:
            rows.append([area, "(not measured in this run)", "–", "–", "–", "–", "–"])
    return rows


def performance_section(docs: list[dict], command: str) -> str:
    """The Markdown between the markers: how it was made, the machines, the table."""
    machines: dict[str, list[str]] = {}
    for doc in docs:
        machines.setdefault(doc["machine"], []).append(doc.get("benchmark", "?"))
    lines = [
        "## Performance",
        "",
        f"Written by `{command}` on {time.strftime('%Y-%m-%d %H:%M %Z')}; each row's own "
        "command is in its last column. Absolute figures move with the machine and its load; "
        "each verdict rests on the ratio measured in the same run (against the plain-numpy "
        "oracle, a reference variant, the ridge filters or the camera's frame interval at "
        "15 frames/s = 66.7 ms). Rows whose target is an absolute budget say so.",
        "",
    ]
    if any(doc.get("quick") for doc in docs):
        lines += ["Rows marked (quick) ran on tiny inputs (`--quick`): not comparable.", ""]
    lines += ["Machine at the start of each benchmark:", ""]
    for machine, names in machines.items():
        lines.append(f"- {', '.join(names)}: {machine.removeprefix('machine: ')}")
    lines += [
        "",
        "| area | figure | measured | ratio (same run) | target | verdict | command |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    lines += ["| " + " | ".join(r) + " |" for r in table_rows(docs)]
    return "\n".join(lines)


def replace_section(text: str | None, section: str) -> str:
    """``text`` with the part between the markers replaced by ``section``.

    Examples
    --------
    >>> replace_section("# R\\n\\nintro\\n<!-- performance:start -->\\nold\\n<!-- performance:end -->"
    ...                 "\\nafter\\n", "new")
    '# R\\n\\nintro\\n<!-- performance:start -->\\nnew\\n<!-- performance:end -->\\nafter\\n'
    >>> replace_section(None, "new")
    '# Results\\n\\n<!-- performance:start -->\\nnew\\n<!-- performance:end -->\\n'
    """
    block = f"{START}\n{section}\n{END}"
    if text is None:
        return f"# Results\n\n{block}\n"
    start, end = text.find(START), text.find(END)
    if start < 0 or end < start:
        if start >= 0 or end >= 0:
            raise ResultsError(f"expected {START} before {END}, each once")
        return text.rstrip("\n") + f"\n\n{block}\n"
    return text[:start] + block + text[end + len(END) :]


def write_document(doc_path: Path, section: str) -> None:
    """Re-read ``doc_path`` and replace its performance section (atomic rename)."""
    text = doc_path.read_text() if doc_path.is_file() else None
    new = replace_section(text, section)
    doc_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = doc_path.with_name(f".{doc_path.name}.{os.getpid()}.tmp")
    tmp.write_text(new)
    os.replace(tmp, doc_path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, help="folder of the benchmarks' --json files")
    parser.add_argument("--doc", type=Path, default=Path("docs/results.md"), help="the document")
    parser.add_argument("--command", default="make bench", help="what produced the files")
    args = parser.parse_args(argv)
    try:
        if not args.results.is_dir():
            raise ResultsError(f"{args.results}: expected a folder of benchmark --json files")
        docs = read_results(args.results)
        if not docs:
            raise ResultsError(f"{args.results}: no *.json results files")
        write_document(args.doc, performance_section(docs, args.command))
    except ResultsError as exc:
        print(f"write_results: {exc}", file=sys.stderr)
        return 2
    rows = sum(len(d["rows"]) for d in docs)
    print(f"wrote {rows} rows from {len(docs)} benchmarks into {args.doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
