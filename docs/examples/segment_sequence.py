"""Segment a grasped cable from Python, exactly as ``cablekit segment`` does.

Usage::

    python docs/examples/segment_sequence.py SEQUENCE OUT

``segment_folder`` runs the command's whole job (the flow on the sequence's
crop, the validated defaults, the cable prior and its fallback);
``write_folder_segmentation`` writes the same result folder. Change a field of
``SegmentOptions`` to change what the command's option of that name changes,
e.g. ``SegmentOptions(method="mcor", prior="none")``.
"""

import sys

from cablekit.segment import SegmentOptions, segment_folder, write_folder_segmentation


def main(sequence: str, out: str) -> None:
    run = segment_folder(sequence, SegmentOptions())
    for action, mask in zip(run.result.actions, run.masks, strict=True):
        print(f"action {action.action}: {int(mask.sum())} px ({run.method})")
    print(f"pixels with at least one vote: {int((run.votes > 0).sum())}")
    write_folder_segmentation(out, run)
    # every method's float images are kept: other thresholds need no new flow
    strict = run.result.config.with_thresholds(c0_min=0.3)
    print("mcor, |c0| > 0.3:", [int(m.sum()) for m in run.result.masks("mcor", strict)])


if __name__ == "__main__":
    main(*sys.argv[1:3])
