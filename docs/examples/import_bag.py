"""Import a ROS bag as a CMCor sequence and segment it, as ``cablekit import-bag``
then ``cablekit segment`` do.

Usage::

    python docs/examples/import_bag.py BAG OUT [COLOUR_TOPIC DEPTH_TOPIC]

A bag that ``cablekit export-bag`` wrote needs no topics: its export info
restores the topics, frames, flow crop and metadata. A recording from a robot
needs at least the colour topic (``--list`` of ``import-bag`` shows them); the
gripper comes from TF (``base_link`` to ``tool0``) and the actions are detected
in its trajectory. ``OUT/sequence`` gets the sequence and ``OUT/segmentation``
the result folder.
"""

import sys
from pathlib import Path

from cablekit.io.bags_import import import_bag
from cablekit.io.bags_info import ImportRequest, resolve_import
from cablekit.segment import SegmentOptions, segment_folder, write_folder_segmentation


def main(bag: str, out: str, colour: str | None = None, depth: str | None = None) -> None:
    request = ImportRequest(colour=colour, depth=depth)
    config = resolve_import(Path(bag), request)
    report = import_bag(Path(bag), Path(out) / "sequence", config)
    print(f"imported: {report.summary()}")
    run = segment_folder(Path(out) / "sequence", SegmentOptions())
    for action, mask in zip(run.result.actions, run.masks, strict=True):
        print(f"action {action.action}: {int(mask.sum())} px ({run.method})")
    write_folder_segmentation(Path(out) / "segmentation", run)


if __name__ == "__main__":
    main(*sys.argv[1:5])
