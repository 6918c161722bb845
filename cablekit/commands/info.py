"""``cablekit info SEQUENCE``: what a sequence holds, what it lacks, what is unusable."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from cablekit.io import read_sequence
from cablekit.sequence import Sequence, split_actions, unusable_actions


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "info",
        help="describe a CMCor sequence folder",
        description="Frames, actions, samples kept after delta_g sub-sampling, camera, gripper depth, "
        "and which optional parts are missing.",
    )
    p.add_argument(
        "sequence",
        type=Path,
        metavar="SEQUENCE",
        help="a CMCor sequence folder (actions_gripper.json and rgb_*.png)",
    )
    p.add_argument(
        "--delta-g",
        type=float,
        default=0.001,
        metavar="M",
        help="gripper sample step delta_g, metres, as in segment (default: 0.001)",
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=run)


def describe(sequence: Sequence, delta_g: float) -> dict:
    """A JSON-ready summary of a sequence; ``warnings`` lists the unusable actions."""
    first = sequence[0]
    camera = sequence.camera
    depth = sequence.gripper_depth()
    actions = split_actions(sequence, delta_g)
    return {
        "warnings": unusable_actions(sequence, actions),
        "name": sequence.name,
        "frames": len(sequence),
        "image_size": list(sequence.metadata.image_size),
        "target_index": sequence.target_index,
        "actions": [
            {
                "action": a.action,
                "images": len(sequence.action_indices(a.action)),
                "samples_kept": len(a),
                "direction": [round(float(c), 4) for c in a.direction],
                "gripper_range_m": round(
                    float(a.gripper_displacement.max() - a.gripper_displacement.min()), 4
                )
                if len(a)
                else 0.0,
            }
            for a in actions
        ],
        "camera_matrix": None if camera is None else camera.K.round(3).tolist(),
        "gripper_depth_m": None if depth is None else round(depth, 4),
        "crop": None
        if sequence.metadata.crop is None
        else {
            "origin": list(sequence.metadata.crop.origin),
            "size": list(sequence.metadata.crop.size),
            "scale_factor": sequence.metadata.crop.scale_factor,
        },
        "has_depth": first.depth is not None,
        "has_arm_masks": first.arm_mask is not None,
        "has_grasped_segment": sequence.grasped_segment is not None,
    }


def _missing(info: dict) -> list[str]:
    checks = {
        "depth images": info["has_depth"],
        "arm masks": info["has_arm_masks"],
        "grasped_cable_00000000.png": info["has_grasped_segment"],
        "camera_matrix": info["camera_matrix"] is not None,
        "gripper depth (robot_base_to_camera_transform or gripper_depth)": info["gripper_depth_m"]
        is not None,
        "actions": bool(info["actions"]),
    }
    return [name for name, ok in checks.items() if not ok]


def run(args: argparse.Namespace) -> int:
    sequence = read_sequence(args.sequence)
    info = describe(sequence, args.delta_g)
    info["missing"] = _missing(info)
    for line in info["warnings"]:
        print(f"cablekit info: warning: {line}", file=sys.stderr)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    w, h = info["image_size"]
    print(f"sequence      {info['name']}")
    print(f"frames        {info['frames']} ({w}x{h}), target image {info['target_index']}")
    for a in info["actions"]:
        print(
            f"action {a['action']:<6} {a['images']} images, {a['samples_kept']} samples kept "
            f"(delta_g {args.delta_g * 1000:g} mm), range {a['gripper_range_m'] * 1000:.1f} mm, "
            f"direction {a['direction']}"
        )
    print(f"camera        {info['camera_matrix'] if info['camera_matrix'] else 'unknown'}")
    depth = info["gripper_depth_m"]
    print(f"gripper depth {'unknown' if depth is None else f'{depth:.3f} m'}")
    if info["crop"]:
        c = info["crop"]
        print(f"flow crop     origin {c['origin']}, size {c['size']}, scale {c['scale_factor']}")
    print(f"missing       {', '.join(info['missing']) if info['missing'] else 'nothing'}")
    return 0
