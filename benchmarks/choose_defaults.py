"""Choose ``cablekit segment``'s and ``explore --flow dis``'s defaults on VALIDATION only.

Reads the segmentation caches of ``cablekit evaluate DATASET --out EVAL --flow dis
--arm-masks on --photometric-max 30`` runs (one or more datasets; only their validation
sequences are read), computes the shipped model's cable prior of every validation target
image and searches, over all those validation sequences together (mean F_0.4 of the union,
the paper's objective):

* A: MCor (c0_min, R2_min; exact search);
* B: MCor + model prior (c0_min, R2_min, prior_min; exact search);
* C: B + seed growing (its bounds on the reported grid of ``evaluate.grow_search``).

It prints the validation F of each and the values of
:data:`cablekit.interactive.config.DIS_MCOR_THRESHOLDS` (A),
:data:`~cablekit.interactive.config.FUSED_THRESHOLDS` (C where growing beats B, else B
without growing) and :data:`~cablekit.interactive.config.SEGMENT_DEFAULT` (the best of A,
B, C; a tie goes to the simpler one). Rerun it when the shipped model changes.

Usage::

    python benchmarks/choose_defaults.py DATASET1 EVAL1 [DATASET2 EVAL2 ...]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cablekit.detect.prior import model_prior
from cablekit.evaluate import EvaluationOptions
from cablekit.evaluate.cache import options_cache_dir
from cablekit.evaluate.grow_search import search_growth
from cablekit.evaluate.scores import scores_from_result
from cablekit.evaluate.search import search_thresholds
from cablekit.interactive.result_folder import read_segmentation_result
from cablekit.io import CMCorDataset

OPTIONS = EvaluationOptions(flow="dis", arm_masks="on", photometric_max=30.0)


def validation_scores(pairs: list[tuple[Path, Path]]):
    """(without prior, with the model prior) scores of every validation sequence."""
    plain, prior = [], []
    for root, evaluation in pairs:
        ds = CMCorDataset(root)
        for name in ds.split_names("validation"):
            result = read_segmentation_result(options_cache_dir(evaluation, OPTIONS, name))
            truth = ds.annotation(name).mask
            rgb = ds.read(name).target_frame().rgb
            plain.append(scores_from_result(result, truth))
            prior.append(scores_from_result(result, truth, model_prior(rgb), target_image=rgb))
    return plain, prior


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("pairs", nargs="+", type=Path, help="DATASET EVAL [DATASET EVAL ...]")
    ap.add_argument("--json", type=Path, help="also write the choice here")
    args = ap.parse_args()
    if len(args.pairs) % 2:
        ap.error("expected DATASET EVAL pairs")
    pairs = list(zip(args.pairs[::2], args.pairs[1::2], strict=True))
    plain, prior = validation_scores(pairs)
    key = ("mcor_prior", 0.4)
    a = search_thresholds(plain, (0.4,), ("mcor",))[("mcor", 0.4)]
    b_all = search_thresholds(prior, (0.4,), ("mcor_prior",))
    c = search_growth(prior, b_all)[key]
    b = b_all[key]
    grows = c.thresholds != b.thresholds and c.validation.f_beta > b.validation.f_beta + 1e-9
    fused = dict(c.thresholds if grows else b.thresholds)
    for name in ("grow_c0_min", "grow_occluded", "grow_colour"):
        fused.setdefault(name, None)
    candidates = [
        ("A", ("mcor", "none"), a.validation.f_beta),
        ("B", ("mcor_prior", "model"), b.validation.f_beta),
        ("C", ("mcor_prior", "model"), c.validation.f_beta if grows else -1.0),
    ]
    best = candidates[0]
    for cand in candidates[1:]:
        if cand[2] > best[2] + 1e-9:
            best = cand
    print(f"{len(plain)} validation sequences from {len(pairs)} datasets")
    print("| combination | validation R | P | F_0.4 | thresholds |")
    print("|---|---|---|---|---|")
    for label, choice in (("A: MCor", a), ("B: MCor + model prior", b), ("C: B + growing", c)):
        v = choice.validation
        t = ", ".join(f"{k} {val}" for k, val in choice.thresholds.items())
        print(f"| {label} | {v.recall:.3f} | {v.precision:.3f} | {v.f_beta:.3f} | {t} |")
    print(f"\nDIS_MCOR_THRESHOLDS = {a.thresholds}")
    print(f"FUSED_THRESHOLDS = {fused}  # growing {'chosen' if grows else 'not chosen'}")
    print(f"SEGMENT_DEFAULT = {best[1]}  # {best[0]}")
    if args.json:
        args.json.write_text(json.dumps({
            "validation_sequences": len(plain),
            "A": {"thresholds": a.thresholds, "f": a.validation.f_beta},
            "B": {"thresholds": b.thresholds, "f": b.validation.f_beta},
            "C": {"thresholds": c.thresholds, "f": c.validation.f_beta},
            "DIS_MCOR_THRESHOLDS": a.thresholds,
            "FUSED_THRESHOLDS": fused,
            "SEGMENT_DEFAULT": list(best[1]),
        }, indent=1))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
