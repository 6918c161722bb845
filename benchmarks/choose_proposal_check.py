"""Choose the checked sampler's thresholds (``ProposalCheckConfig``) on VALIDATION explorations.

Reads explorations made with ``cablekit explore --sampler paper`` (validation seeds only) and
replays every proposal Algorithm 1 made, in the target image of the step it was made in:
the step's cable prior (the shipped model, as the loop computes it), the latest grasp's
masks, votes, depth and previous grasps, then the checker of
:mod:`cablekit.explore.proposals` for each setting of a small grid. Each proposal's
segment after the check (kept or moved; dropped ones have none) is scored against the
simulator's instance masks of that target image with Table VII's rule
(:func:`cablekit.grasp.categorize_proposal`).

Per setting it prints: proposals on the explored cable, on another cable and on the
background after the check, and the paper sampler's own proposals that were on the
explored cable but were dropped or moved off it ("lost"). The objective: the fewest
wrong outcomes, proposals tried off the explored cable (background + other cable) and
proposals lost alike, then the most proposals on the explored cable. ``--detail`` prints each proposal under the defaults instead.

Usage::

    python benchmarks/choose_proposal_check.py EXPLORATION [EXPLORATION ...] [--detail]
"""

from __future__ import annotations

import argparse
import itertools
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from cablekit.detect.prior import TRUTH_DIR, TRUTH_GLOB, model_prior
from cablekit.explore import ProposalCheckConfig, ProposalChecker, load_exploration, target_view
from cablekit.explore.cable_view import colour_palette, image_lab
from cablekit.explore.config import scaled_sampler_config
from cablekit.explore.records import CableExploration
from cablekit.explore.report import proposal_objects
from cablekit.grasp import ProposalCategory, categorize_proposal, instance_labels
from cablekit.io import BUFFERS_DIR, read_mask, read_sequence

#: The grid searched (every combination).
GRID = {
    "colour_max": (6.0, 10.0, 15.0),
    "lightness_weight": (0.5, 1.0),
    "colour_share": (0.3, 0.5),
    "instance_overlap": (0.5, 0.9),
    "drop_other_instance": (True, False),
    "max_move": (0.03, 0.05, 0.08),
}


@dataclass
class Step:
    """One proposal step of a paper-sampler exploration, rebuilt from its files."""

    rgb: np.ndarray
    prior: np.ndarray
    depth: np.ndarray
    camera: object
    segmentation: np.ndarray
    previous: np.ndarray
    blacklist: np.ndarray
    labels: np.ndarray
    target: int
    proposals: list
    colour: np.ndarray  # (N, 3) CIELAB of the first grasp's drawn segment
    name: str = ""


def _truth_labels(sequence_dir: Path) -> np.ndarray:
    files = sorted((sequence_dir / TRUTH_DIR).glob(TRUTH_GLOB))
    return instance_labels([read_mask(f) for f in files])


def cable_steps(root: Path, record: CableExploration) -> list[Step]:
    """The proposal steps of one explored cable (step ``s`` follows grasp ``s - 1``)."""
    proposals = proposal_objects(root, record)
    folder = root / "exploration" / record.name
    blacklist, colour = None, np.zeros((0, 3))
    steps = []
    for s in range(1, len(record.grasps) + 1):
        chosen = [i for i, p in enumerate(record.proposals) if p.step == s]
        if not chosen and s > 1:
            continue
        name = record.grasps[s - 1].sequence
        seq = read_sequence(root / BUFFERS_DIR / name)
        target = seq.target_frame()
        masks = sorted(folder.glob(f"{name}_mcor_action*.png"))
        segmentation = np.logical_or.reduce([read_mask(m) for m in masks])
        prior = model_prior(target.rgb)
        if blacklist is None:  # the first grasp: the drawn segment's colours, as in the loop
            blacklist = np.zeros(segmentation.shape, bool)
            drawn = seq.grasped_segment & ~seq[0].arm_mask
            colour = image_lab(seq[0].rgb)[drawn]
        if not chosen:
            continue
        steps.append(
            Step(
                target.rgb,
                prior,
                target.depth,
                seq.camera,
                segmentation,
                np.array([g.aim for g in record.grasps[:s]]),
                blacklist.copy(),
                _truth_labels(root / BUFFERS_DIR / name),
                record.target_cable + 1,
                [proposals[i] for i in chosen],
                colour,
                name,
            )
        )
        for i in chosen:
            if not record.proposals[i].reachable:
                blacklist |= proposals[i].full_mask(blacklist.shape)
    return steps


def score(
    steps: list[Step], config: ProposalCheckConfig, width: int, detail: bool = False
) -> dict[str, int]:
    """Categories of the checked proposals over all steps (see the module docstring); with
    ``detail`` one line per proposal: pixel, category before, outcome, category after."""
    sampler = scaled_sampler_config(width)
    out = dict.fromkeys(("on", "other", "background", "dropped", "lost", "paper_off"), 0)
    seconds = 0.0
    for st in steps:
        start = time.perf_counter()
        palette = colour_palette(st.colour, config)
        view = target_view(st.rgb, st.prior, st.segmentation, palette, config)
        seconds += time.perf_counter() - start
        checker = ProposalChecker(
            view,
            st.depth,
            st.camera,
            st.previous,
            sampler,
            config,
            np.random.default_rng(0),
            st.blacklist,
        )
        for p in st.proposals:
            before = categorize_proposal(p.full_mask(st.labels.shape), True, st.labels, st.target)
            was_on = before == ProposalCategory.CORRECT_REACHABLE
            out["paper_off"] += not was_on
            start_check = time.perf_counter()
            result = checker.check(p)
            seconds += time.perf_counter() - start_check
            if detail:
                after = "-"
                if result.proposal is not None:
                    seg = result.proposal.full_mask(st.labels.shape)
                    after = categorize_proposal(seg, True, st.labels, st.target).value
                print(f"  {st.name} {p.pixel}: {before.value} -> {result.outcome} -> {after}")
            if result.proposal is None:
                out["dropped"] += 1
                out["lost"] += was_on
                continue
            seg = result.proposal.full_mask(st.labels.shape)
            after = categorize_proposal(seg, True, st.labels, st.target)
            key = {
                ProposalCategory.CORRECT_REACHABLE: "on",
                ProposalCategory.WRONG_CABLE: "other",
                ProposalCategory.BACKGROUND: "background",
            }[after]
            out[key] += 1
            out["lost"] += was_on and key != "on"
    if detail:
        print(f"checking: {1000 * seconds / max(len(steps), 1):.0f} ms per proposal step")
    return out


def _rank(row: tuple) -> tuple[int, int]:
    """Fewest wrong outcomes (proposals tried off the explored cable and its own proposals
    lost, alike), then the most proposals on it."""
    r = row[1]
    return (r["other"] + r["background"] + r["lost"], -r["on"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("explorations", nargs="+", type=Path, help="paper-sampler explorations")
    parser.add_argument(
        "--detail", action="store_true", help="each proposal under the defaults, then stop"
    )
    args = parser.parse_args()
    steps, width = [], 640
    for root in args.explorations:
        for record in load_exploration(root):
            steps += cable_steps(root, record)
            width = int(record.config.get("width", width))
    n = sum(len(s.proposals) for s in steps)
    print(f"{len(steps)} proposal steps, {n} proposals of the paper's sampler")
    if args.detail:
        print(score(steps, ProposalCheckConfig(), width, detail=True))
        return
    rows = []
    for values in itertools.product(*GRID.values()):
        config = replace(ProposalCheckConfig(), **dict(zip(GRID, values, strict=True)))
        rows.append((values, score(steps, config, width)))
    print(" | ".join([*GRID, "on", "other", "background", "dropped", "lost", "paper off"]))
    for values, r in sorted(rows, key=_rank):
        cells = [*map(str, values), *(str(r[k]) for k in r if k != "paper_off")]
        print(" | ".join([*cells, str(r["paper_off"])]))


if __name__ == "__main__":
    main()
