"""Failure-case panels of MCor with DIS flow vs the fused method vs the truth (issue 12).

Picks, from the test split of a simulated dataset (validation when the test split has
none), one sequence per hard case, from the simulator's ground truth
(``ground_truth/cables.json`` and the instance masks):

* **entangled**: a tightly entangled scene (``scene.entangled``);
* **crossing**: the grasped cable touches or crosses another one in the target image
  (the most contact pixels);
* **dark cable**: the grasped cable is dark (the lowest luminance of its colour);
* **moved neighbour**: another cable was bumped (the largest ``max_displacement``).

Per case one row of panels over the board crop: the target image, MCor, MCor + the
model prior (the fused defaults: growing where validation chose it), MCor + the truth
prior + growing (the ceiling of a perfect prior), each drawn as true positives (green), false positives (red) and misses (blue)
against the annotation, with R / P / F_0.4 of the whole image. MCor's and the truth
prior's thresholds (and growing bounds) are searched on the VALIDATION split; the model
prior's are the fused defaults (``SegmentationConfig.fused``).

Usage (after ``cablekit evaluate DATASET --out EVAL --flow dis --arm-masks on
--photometric-max 30``, whose segmentation cache it reads)::

    python tools/failure_panels.py DATASET EVAL --out docs/failure_panels.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np

from cablekit.detect.prior import model_prior, truth_prior
from cablekit.evaluate import EvaluationOptions
from cablekit.evaluate.cache import options_cache_dir
from cablekit.evaluate.grow_search import search_growth
from cablekit.evaluate.metrics import confusion, metrics_from_confusion, union_mask
from cablekit.evaluate.scores import method_masks, scores_from_result
from cablekit.evaluate.search import search_thresholds
from cablekit.interactive import FUSED_THRESHOLDS
from cablekit.interactive.grow import growth_from
from cablekit.interactive.result_folder import read_segmentation_result
from cablekit.io import CMCorDataset, write_image_rgb

CASES = ("entangled", "crossing", "dark cable", "moved neighbour")


def cable_facts(ds: CMCorDataset, name: str, truth: np.ndarray) -> dict[str, float]:
    """How strongly a sequence shows each case (0: not at all), from its ground truth."""
    folder = ds.sequence_dir(name) / "ground_truth"
    doc = json.loads((folder / "cables.json").read_text())
    cables = doc["cables"]
    grasped = next(c for c in cables if c.get("grasped"))
    others = [c for c in cables if not c.get("grasped")]
    contact = 0
    ring = cv2.dilate(truth.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool) & ~truth
    for c in others:
        mask = cv2.imread(str(folder / f"instance_mask_{c['id']:02d}.png"), cv2.IMREAD_GRAYSCALE)
        if mask is not None and mask.shape == truth.shape:
            contact += int(np.count_nonzero(ring & (mask > 0)))
    rgb = np.asarray(grasped["rgba"][:3], float)
    luminance = float(rgb @ np.array([0.299, 0.587, 0.114]))
    return {
        "entangled": float(bool(doc["scene"].get("entangled"))) + contact * 1e-6,
        "crossing": float(contact),
        "dark cable": max(0.0, 0.3 - luminance),
        "moved neighbour": max([float(c.get("max_displacement", 0.0)) for c in others] or [0.0]),
    }


def load_split(ds, names, cache_of, prior_kind):
    out = []
    for name in names:
        result = read_segmentation_result(cache_of(name))
        gt = ds.annotation(name).mask
        seq = ds.read(name)
        if prior_kind == "model":
            prior = model_prior(seq.target_frame().rgb)
        elif prior_kind == "truth":
            prior = truth_prior(ds.sequence_dir(name), gt.shape)
        else:
            prior = None
        out.append(scores_from_result(result, gt, prior, target_image=seq.target_frame().rgb))
    return out


def outcome_picture(rgb: np.ndarray, mask: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """The image dimmed, true positives green, false positives red, misses blue."""
    out = (0.45 * rgb).astype(np.uint8)
    out[mask & truth] = (40, 220, 40)
    out[mask & ~truth] = (235, 40, 40)
    out[~mask & truth] = (60, 110, 255)
    return out


def label(image: np.ndarray, lines: list[str]) -> np.ndarray:
    bar = np.full((16 * len(lines) + 6, image.shape[1], 3), 255, np.uint8)
    for i, text in enumerate(lines):
        cv2.putText(bar, text, (4, 15 + 16 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1,
                    cv2.LINE_AA)  # fmt: skip
    return np.vstack([bar, image])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dataset", type=Path)
    ap.add_argument("evaluation", type=Path, help="a cablekit evaluate --flow dis output folder")
    ap.add_argument("--out", type=Path, required=True, help="PNG to write")
    ap.add_argument("--zoom", type=float, default=1.6, help="scale of the board crop")
    args = ap.parse_args()
    ds = CMCorDataset(args.dataset)
    options = EvaluationOptions(flow="dis", arm_masks="on", photometric_max=30.0)

    def cache_of(name: str) -> Path:
        return options_cache_dir(args.evaluation, options, name)

    validation, test = ds.split_names("validation"), ds.split_names("test")
    val_none = load_split(ds, validation, cache_of, "none")
    val_truth = load_split(ds, validation, cache_of, "truth")
    mcor_t = search_thresholds(val_none, (0.4,), ("mcor",))[("mcor", 0.4)].thresholds
    truth_choice = search_growth(
        val_truth, search_thresholds(val_truth, (0.4,), ("mcor_prior",))
    )[("mcor_prior", 0.4)].thresholds
    fused = dict(FUSED_THRESHOLDS)
    variants = (("mcor", "none", mcor_t), ("mcor_prior", "model", fused),
                ("mcor_prior", "truth", truth_choice))  # fmt: skip

    pool = test or validation
    facts = {n: cable_facts(ds, n, ds.annotation(n).mask) for n in pool}
    rows, used = [], set()
    for case in CASES:
        ranked = sorted(pool, key=lambda n, c=case: -facts[n][c])
        pick = next((n for n in ranked if n not in used and facts[n][case] > 0), None)
        if pick is None:
            pick = next((n for n in ranked if facts[n][case] > 0), None)
        if pick is None:
            print(f"{case}: no sequence shows it")
            continue
        used.add(pick)
        seq = ds.read(pick)
        rgb = seq.target_frame().rgb
        gt = ds.annotation(pick).mask
        crop = seq.metadata.crop
        x, y = crop.origin if crop is not None else (0, 0)
        w, h = crop.size if crop is not None else gt.shape[::-1]
        size = (round(w * args.zoom), round(h * args.zoom))

        def cut(image, x=x, y=y, w=w, h=h, size=size):
            return cv2.resize(image[y : y + h, x : x + w], size, interpolation=cv2.INTER_NEAREST)

        panels = [label(cut(rgb), [f"{case}: {pick}", "target image"])]
        for method, prior_kind, thresholds in variants:
            (scores,) = load_split(ds, [pick], cache_of, prior_kind)
            mask = union_mask(method_masks(scores, method, thresholds))
            m = metrics_from_confusion(confusion(mask, gt), 0.4)
            grown = ", grow" if growth_from(thresholds) is not None else ""
            name = {"none": "MCor", "model": f"+ model prior{grown} (defaults)",
                    "truth": f"+ truth prior{grown}"}  # fmt: skip
            panels.append(label(cut(outcome_picture(rgb, mask, gt)), [
                name[prior_kind], f"R {m.recall:.2f} P {m.precision:.2f} F {m.f_beta:.2f}"]))  # fmt: skip
            print(f"{case:16s} {pick} {name[prior_kind]:20s} R {m.recall:.3f} P {m.precision:.3f} "
                  f"F0.4 {m.f_beta:.3f}")  # fmt: skip
        height = max(p.shape[0] for p in panels)
        panels = [np.pad(p, ((0, height - p.shape[0]), (0, 4), (0, 0)), constant_values=255)
                  for p in panels]  # fmt: skip
        rows.append(np.hstack(panels))
    if not rows:
        print("nothing to draw")
        return 1
    width = max(r.shape[1] for r in rows)
    rows = [np.pad(r, ((0, 6), (0, width - r.shape[1]), (0, 0)), constant_values=255) for r in rows]
    legend = label(np.full((4, width, 3), 255, np.uint8), [
        "green: true positive, red: false positive, blue: missed (against the annotation); "
        "MCor / truth-prior thresholds searched on validation, model prior: the fused defaults"])  # fmt: skip
    write_image_rgb(args.out, np.vstack([legend, *rows]))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
