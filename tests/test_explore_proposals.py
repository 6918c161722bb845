"""The checked sampler (cablekit.explore.proposals): proposals kept, moved or dropped on a drawn
target image with its prior, and the outcomes in the records, the report and the command."""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
import pytest

from cablekit.camera import Camera
from cablekit.errors import InputError
from cablekit.explore import (
    CHECK_OUTCOMES,
    EXPLORE_SAMPLERS,
    ExploreConfig,
    ProposalCheckConfig,
    ProposalChecker,
    target_view,
)
from cablekit.explore.cable_view import (
    colour_palette,
    explored_instances,
    image_lab,
    palette_matches,
)
from cablekit.explore.proposals import check_counts
from cablekit.explore.propose import CableState, GraspTarget, proposal_checker
from cablekit.explore.records import CableExploration, CablePaths, ProposalRecord
from cablekit.explore.report import _check_lines
from cablekit.grasp import GraspProposal, GraspSamplerConfig, SegmentPose, SegmentPoseConfig

H, W = 120, 160
RED, BLUE, GREY = (200, 30, 30), (30, 40, 200), (128, 128, 128)
#: Rows of the explored red cable, of a second red cable and columns of a blue one.
EXPLORED_ROWS, OTHER_RED_ROWS, BLUE_COLS = (58, 66), (90, 98), (100, 108)


def _scene() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Image, prior and current segmentation: a red cable across (rows 58-65), a second red
    one below it (rows 90-97), a blue one down from the top (columns 100-107, rows 0-39) on a
    grey background; the segmentation covers the first red cable's left part."""
    image = np.full((H, W, 3), GREY, np.uint8)
    image[slice(*EXPLORED_ROWS), 10:150] = RED
    image[slice(*OTHER_RED_ROWS), 10:150] = RED
    image[0:40, slice(*BLUE_COLS)] = BLUE
    prior = (image != np.array(GREY, np.uint8)).any(axis=2).astype(np.float32)
    segmentation = np.zeros((H, W), bool)
    segmentation[slice(*EXPLORED_ROWS), 10:60] = True
    return image, prior, segmentation


CAMERA = Camera.from_intrinsics(200.0, 200.0, 80.0, 60.0, W, H)
DEPTH = np.ones((H, W), np.float32)  # 1 m everywhere: 0.05 m = 10 px
SAMPLER = GraspSamplerConfig(
    min_distance=0.05, window_px=20, min_area_px=30, max_area_px=400,
    pose=SegmentPoseConfig(min_points=10),
)  # fmt: skip
#: The previous grasp, at pixel (35, 61) of the explored cable.
PREVIOUS = CAMERA.backproject(np.array([[35.0, 61.0]]), np.array([1.0]))


def _proposal(rows: tuple[int, int], cols: tuple[int, int]) -> GraspProposal:
    """A proposal whose segment is the rectangle ``rows`` x ``cols`` (end exclusive)."""
    (r0, r1), (c0, c1) = rows, cols
    pose = SegmentPose(np.zeros(3), np.array([1.0, 0.0, 0.0]), 50)
    mask = np.ones((r1 - r0, c1 - c0), bool)
    return GraspProposal(((c0 + c1) // 2, (r0 + r1) // 2), (c0, r0, c1 - c0, r1 - r0), mask,
                         pose, 2, 1.0, 3.0, 0.0)  # fmt: skip


def _checker(
    config: ProposalCheckConfig | None = None, sampler: GraspSamplerConfig = SAMPLER
) -> ProposalChecker:
    config = config or ProposalCheckConfig()
    image, prior, segmentation = _scene()
    view = target_view(image, prior, segmentation, None, config)
    return ProposalChecker(view, DEPTH, CAMERA, PREVIOUS, sampler, config,
                           np.random.default_rng(0))  # fmt: skip


def test_the_view_finds_the_explored_instance_and_its_colour():
    image, prior, segmentation = _scene()
    view = target_view(image, prior, segmentation)
    assert len(view.explored) == 1
    explored = view.labels == view.explored[0]
    assert explored[segmentation].all()
    assert explored[slice(*EXPLORED_ROWS), 140].all() and not explored[94, 80]
    assert not explored[20, 103]
    # both red cables have the explored colour, the blue one and the background not
    assert view.colour[60, 140] and view.colour[94, 80]
    assert not view.colour[20, 103] and not view.colour[5, 5]
    assert (view.explored_mask == explored).all()


def test_the_explored_cable_keeps_the_pieces_its_instances_break_into():
    labels = np.zeros((10, 100), np.uint16)
    labels[2, 0:60] = 1  # the explored cable, half segmented
    labels[2, 62:80] = 2  # a piece of it past a crossing, mostly segmented
    labels[6, 0:100] = 3  # a cable of the same colour the segmentation grew onto a little
    colour = labels > 0
    segmentation = np.zeros_like(colour)
    segmentation[2, 0:30] = segmentation[2, 64:80] = segmentation[6, 0:10] = True
    assert explored_instances(labels, segmentation, colour, 0.5) == (1, 2)
    assert explored_instances(labels, segmentation, colour, 0.95) == (1,)
    assert explored_instances(labels, np.zeros_like(colour), colour, 0.5) == ()


def test_the_palette_keeps_a_striped_cable_and_leaves_out_stray_pixels():
    lab = image_lab(np.array([[RED] * 60 + [(240, 200, 200)] * 30 + [GREY] * 2], np.uint8))
    config = ProposalCheckConfig()
    palette = colour_palette(lab[0], config)
    assert len(palette) == 90  # red and the pale stripes; 2 of 92 grey < 5 %
    assert palette_matches(lab, np.ones((1, 92), bool), palette, config)[0].tolist() == (
        [True] * 90 + [False] * 2
    )
    # L counts half: a darker red (shading) still matches
    dark = image_lab(np.array([[(180, 27, 27)]], np.uint8))
    assert palette_matches(dark, np.ones((1, 1), bool), palette, config)[0, 0]


def test_a_proposal_on_the_explored_cable_is_kept():
    checker = _checker()
    proposal = _proposal((58, 66), (120, 140))
    result = checker.check(proposal)
    assert result.outcome == "kept"
    assert result.proposal is proposal


def test_a_proposal_on_the_background_beside_the_cable_moves_onto_it():
    checker = _checker()
    result = checker.check(_proposal((70, 78), (110, 130)))  # 5 px below the red cable
    assert result.outcome == "moved: no cable"
    moved = result.proposal
    # the nearest cable pixels are row 65 above the segment; the first of them is column 110
    assert moved.pixel == (110, 65)
    # Algorithm 1's 20 px window around it, cut to the cable: rows 58-65, columns 100-119
    assert moved.bbox == (100, 58, 20, 8)
    assert moved.area == 160
    assert moved.vote_level == 2
    u, v = CAMERA.project(moved.pose.center[None])[0][0]
    assert 100 <= u <= 119 and 58 <= v <= 65
    assert abs(moved.pose.axis[0]) == pytest.approx(1.0, abs=1e-6)  # along the cable
    assert moved.eccentricity == pytest.approx(np.sqrt(399 / 63))


def test_a_move_does_not_take_a_segment_already_proposed():
    checker = _checker()
    first = checker.check(_proposal((70, 78), (110, 130))).proposal
    second = checker.check(_proposal((70, 78), (110, 130))).proposal
    assert first.bbox == (100, 58, 20, 8) and second is not None
    assert not (first.full_mask((H, W)) & second.full_mask((H, W))).any()
    # nor a segment kept before (the robot tried it)
    checker = _checker()
    kept = checker.check(_proposal((58, 66), (100, 120)))
    moved = checker.check(_proposal((70, 78), (110, 130))).proposal
    assert kept.outcome == "kept" and moved.bbox[0] >= 120


def test_a_proposal_too_far_from_the_cable_is_dropped():
    checker = _checker()
    result = checker.check(_proposal((75, 83), (110, 130)))  # 10 px below: row 65 is 10 px off
    assert result.outcome == "moved: no cable"
    far = _checker(ProposalCheckConfig(max_move=0.04))  # 8 px
    assert far.check(_proposal((75, 83), (110, 130))).outcome == "dropped: no cable"


def test_a_proposal_on_a_cable_of_another_colour_is_rejected():
    checker = _checker()
    result = checker.check(_proposal((10, 30), BLUE_COLS))  # 28 px above the red cable
    assert result.outcome == "dropped: other colour"
    assert result.proposal is None
    # nearer than max_move to the explored cable, it moves there instead
    near = checker.check(_proposal((20, 40), BLUE_COLS))  # rows 20-39: 18 px; 0.1 m = 20 px
    assert near.outcome == "dropped: other colour"
    wide = _checker(ProposalCheckConfig(max_move=0.1)).check(_proposal((20, 40), BLUE_COLS))
    assert wide.outcome == "moved: other colour"
    assert wide.proposal.bbox[1] == 58 and wide.proposal.bbox[3] == 8


def test_a_proposal_on_another_cable_of_the_same_colour_is_another_instance():
    drop = _checker(ProposalCheckConfig(drop_other_instance=True))
    result = drop.check(_proposal(OTHER_RED_ROWS, (120, 140)))  # 24 px below
    assert result.outcome == "dropped: other instance"
    assert result.proposal is None
    # by default the colour decides when the move fails: instances err more often
    proposal = _proposal(OTHER_RED_ROWS, (120, 140))
    kept = _checker().check(proposal)
    assert kept.outcome == "kept: other instance" and kept.proposal is proposal
    # nearer than max_move it moves onto the explored one
    wide = _checker(ProposalCheckConfig(max_move=0.15)).check(_proposal(OTHER_RED_ROWS, (120, 140)))
    assert wide.outcome == "moved: other instance"
    assert wide.proposal.bbox[1] == 58


def test_a_move_keeps_its_distance_from_the_previous_grasp():
    # background below the previous grasp (35, 61): the cable pixels within 10 px of it
    # are columns 18-51, all nearer than D_min = 0.1 m (20 px at 1 m) to the grasp
    checker = _checker(sampler=replace(SAMPLER, min_distance=0.1))
    assert checker.check(_proposal((70, 78), (28, 42))).outcome == "dropped: no cable"
    # with D_min = 0.05 m the segment at columns 15-34 (centre 10.5 px away) is far enough
    moved = _checker().check(_proposal((70, 78), (28, 42)))
    assert moved.outcome == "moved: no cable"
    assert moved.proposal.distance >= 0.05


def test_check_config_is_validated():
    with pytest.raises(InputError, match="cable_share"):
        ProposalCheckConfig(cable_share=1.5)
    with pytest.raises(InputError, match="max_move"):
        ProposalCheckConfig(max_move=-1.0)
    with pytest.raises(InputError, match="sampler"):
        ExploreConfig(proposal_sampler="bogus")


def _state(tmp_path) -> CableState:
    record = CableExploration("cable000", 0, "hose", 0, {})
    segmentation = _scene()[2]
    shape = (H, W)
    state = CableState(record, CablePaths(tmp_path, "cable000"), np.zeros(shape, np.uint16),
                        np.zeros(shape, bool), segmentation)  # fmt: skip
    return state


def test_the_paper_sampler_leaves_proposals_to_algorithm_1(tmp_path):
    image, prior, _ = _scene()
    target = GraspTarget(image, DEPTH, prior)
    state = _state(tmp_path)
    rng = np.random.default_rng(0)
    paper = ExploreConfig(width=W, height=H, proposal_sampler="paper")
    assert proposal_checker(CAMERA, state, target, paper, rng) is None
    checked = proposal_checker(CAMERA, state, target, ExploreConfig(width=W, height=H), rng)
    assert isinstance(checked, ProposalChecker)
    assert EXPLORE_SAMPLERS == ("checked", "paper")
    assert ExploreConfig().proposal_sampler == "checked"


def test_the_paper_sampler_fingerprint_is_the_one_before_the_checked_sampler():
    paper = ExploreConfig(proposal_sampler="paper").fingerprint()
    assert "proposal_sampler" not in paper and "proposal_check" not in paper
    checked = ExploreConfig().fingerprint()
    assert checked["proposal_sampler"] == "checked"
    assert checked["proposal_check"]["colour_max"] == ProposalCheckConfig().colour_max
    assert "prior" in ExploreConfig(flow="oracle").fingerprint()  # the checker reads it
    assert "prior" not in ExploreConfig(flow="oracle", proposal_sampler="paper").fingerprint()


def _record(checks: list[str], dropped: list[str]) -> CableExploration:
    proposals = [
        ProposalRecord(1, [0, 0], [0, 0, 1, 1], 1, [0.0] * 3, [1.0, 0, 0], True, "reachable",
                       "correct & reachable", True, "p.png", check=c)
        for c in checks
    ]  # fmt: skip
    rec = CableExploration("cable000", 0, "hose", 0, {}, proposals=proposals)
    rec.dropped = [{"step": 1, "pixel": [3, 4], "outcome": d} for d in dropped]
    return CableExploration.from_dict(rec.to_dict())  # through the JSON form


def test_the_report_counts_the_reasons():
    records = [
        _record(["kept", "moved: no cable", "kept"], ["dropped: no cable"]),
        _record(["moved: other colour"], ["dropped: other colour", "dropped: no cable"]),
    ]
    counts = check_counts(records)
    assert counts == {
        "kept": 2,
        "moved: no cable": 1,
        "moved: other colour": 1,
        "dropped: no cable": 2,
        "dropped: other colour": 1,
    }
    assert list(counts) == [k for k in CHECK_OUTCOMES if k in counts]
    line = _check_lines({"sampler": "checked", "proposal_checks": counts})[0]
    assert "kept: 2, moved: no cable: 1, moved: other colour: 1, dropped: no cable: 2" in line
    assert check_counts([_record([""], [])]) == {}
    assert "as published" in _check_lines({"sampler": "paper", "proposal_checks": {}})[0]


def test_a_record_written_before_the_checked_sampler_reads_back():
    old = _record(["kept"], []).to_dict()
    del old["dropped"]
    for p in old["proposals"]:
        del p["check"], p["moved_from"]
    rec = CableExploration.from_dict(old)
    assert rec.dropped == [] and rec.proposals[0].check == ""


def test_the_command_passes_the_sampler():
    from cablekit.commands.explore import _config

    args = argparse.Namespace(
        cables=1, grasps=2, seed=0, width=640, height=360, flow="dis", method=None,
        prior="model", frames_per_period=20, max_proposals=30, sampler="paper",
    )  # fmt: skip
    assert _config(args).proposal_sampler == "paper"


def test_a_bad_sampler_is_a_usage_error(tmp_path, capsys):
    from cablekit.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["explore", "--out", str(tmp_path / "x"), "--sampler", "bogus"])
    assert exc.value.code == 2
    assert "--sampler" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
