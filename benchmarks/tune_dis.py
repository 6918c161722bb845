"""Choose the DIS preset for the flow input size on VALIDATION sequences only.

Every validation sequence of one or more simulated (or real) datasets is segmented
once per DIS setting of a small grid (OpenCV presets x finest pyramid level), on
the sequence's task-board crop scaled by its ``scale_factor`` (1.5x), with arm
masks and the photometric check of ``cablekit segment``; the thresholds of MCor
and of MCor + the model prior are then searched on those validation sequences
(exact search, union, beta 0.4) and the best validation F_0.4 of each setting is
printed beside its flow time, per flow input size. Test sequences are never read.

Usage::

    nice -n 5 python benchmarks/tune_dis.py DATASET [DATASET ...] --out /tmp/tune_dis

Results are cached per (setting, sequence) under ``--out`` (a rerun only adds what is
missing); the table is also written to ``--out/tune_dis.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

#: The grid: (label, make_flow_estimator options).
SETTINGS = (
    ("ultrafast fs0", {"preset": "ultrafast", "finest_scale": 0}),
    ("ultrafast fs1", {"preset": "ultrafast", "finest_scale": 1}),
    ("ultrafast preset (fs2)", {"preset": "ultrafast", "finest_scale": None}),
    ("fast fs0", {"preset": "fast", "finest_scale": 0}),
    ("medium fs0", {"preset": "medium", "finest_scale": 0}),
)


def _segment(seq_dir: Path, options: dict, cache: Path):
    """The cached or freshly computed segmentation result of one sequence and its flow time."""
    from cablekit.evaluate.cache import evaluation_config, write_cached_result
    from cablekit.flow import sequence_flow_estimator
    from cablekit.interactive import segment_sequence
    from cablekit.interactive.depth import metric_depth_for
    from cablekit.interactive.result_folder import read_segmentation_result
    from cablekit.io import read_sequence

    if (cache / "result.json").is_file():
        return read_segmentation_result(cache)
    sequence = read_sequence(seq_dir)
    flow = sequence_flow_estimator("dis", seq_dir, sequence.metadata.crop, **options)
    config = evaluation_config("on", 30.0)
    result = segment_sequence(sequence, flow, config, metric_depth_for(sequence, "gripper"))
    result.flow = "dis"
    write_cached_result(cache, result)
    return result


def _flow_input_size(seq) -> tuple[int, int]:
    from cablekit.flow.base import scaled_size

    crop = seq.metadata.crop
    if crop is None:
        return tuple(seq.metadata.image_size)
    return scaled_size(crop.size[0], crop.size[1], crop.scale_factor)


def main() -> int:
    from cablekit.detect.prior import model_prior
    from cablekit.evaluate.scores import scores_from_result
    from cablekit.evaluate.search import search_thresholds
    from cablekit.io import CMCorDataset

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("datasets", type=Path, nargs="+", help="CMCor dataset roots")
    ap.add_argument("--out", type=Path, required=True, help="cache and result folder")
    ap.add_argument("--settings", default="", help="comma-separated labels (default: all)")
    args = ap.parse_args()
    wanted = {s.strip() for s in args.settings.split(",") if s.strip()}
    settings = [s for s in SETTINGS if not wanted or s[0] in wanted]
    args.out.mkdir(parents=True, exist_ok=True)

    sequences = []  # (dataset, name, key)
    for root in args.datasets:
        ds = CMCorDataset(root)
        for name in ds.split_names("validation"):
            sequences.append((ds, name, f"{root.name}-{name}"))
    priors, truths, sizes = {}, {}, {}
    for ds, name, key in sequences:
        seq = ds.read(name)
        priors[key] = model_prior(seq.target_frame().rgb)
        truths[key] = ds.annotation(name).mask
        sizes[key] = _flow_input_size(seq)
    print(f"{len(sequences)} validation sequences; flow input sizes {sorted(set(sizes.values()))}")

    rows = []
    for label, options in settings:
        t0 = time.perf_counter()
        val, val_prior, flow_s, frames = [], [], 0.0, 0
        for ds, name, key in sequences:
            cache = args.out / label.replace(" ", "_").replace("(", "").replace(")", "") / key
            result = _segment(ds.sequence_dir(name), options, cache)
            flow_s += result.timings.flow
            frames += result.timings.frames
            val.append(scores_from_result(result, truths[key]))
            val_prior.append(scores_from_result(result, truths[key], priors[key]))
        mcor = search_thresholds(val, (0.4,), ("mcor",))[("mcor", 0.4)]
        fused = search_thresholds(val_prior, (0.4,), ("mcor_prior",))[("mcor_prior", 0.4)]
        row = {
            "setting": label,
            "options": {k: v for k, v in options.items()},
            "flow_ms_per_frame": 1e3 * flow_s / max(frames, 1),
            "frames": frames,
            "mcor_val_f": mcor.validation.f_beta,
            "mcor_thresholds": mcor.thresholds,
            "mcor_prior_val_f": fused.validation.f_beta,
            "mcor_prior_thresholds": fused.thresholds,
            "seconds": time.perf_counter() - t0,
        }
        rows.append(row)
        print(
            f"{label:24s} flow {row['flow_ms_per_frame']:7.1f} ms/frame  "
            f"val F0.4 MCor {row['mcor_val_f']:.3f}  MCor+model prior {row['mcor_prior_val_f']:.3f}",
            flush=True,
        )
    doc = {
        "validation_sequences": [k for _, _, k in sequences],
        "flow_input_sizes": {k: list(v) for k, v in sizes.items()},
        "rows": rows,
        "median_input_pixels": float(np.median([w * h for w, h in sizes.values()])),
    }
    (args.out / "tune_dis.json").write_text(json.dumps(doc, indent=1))
    print("| DIS setting | flow ms/frame | val. F_0.4 MCor | val. F_0.4 MCor + model prior |")
    print("|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['setting']} | {r['flow_ms_per_frame']:.1f} | {r['mcor_val_f']:.3f} | "
            f"{r['mcor_prior_val_f']:.3f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
