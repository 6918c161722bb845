"""Closed-loop multi-grasp exploration (cablekit.explore) on a tiny scene, and reachability."""

from __future__ import annotations

import json

import numpy as np
import pytest
from tiny_sim import TINY

from cablekit.explore import (
    EXPLORATION_DIR,
    ExploreConfig,
    ReachabilityConfig,
    aligned_vote_images,
    check_reachability,
    explore,
    load_exploration,
    scaled_sampler_config,
    static_collision,
    write_exploration_report,
)
from cablekit.grasp import ProposalCategory, categorize_proposal
from cablekit.io import (
    BUFFERS_DIR,
    MULTIGRASP_FILE,
    is_complete_sequence,
    read_annotation,
    read_mask,
    read_multigrasp,
    read_sequence,
)
from cablekit.sim.interaction import Grasp, InteractionConfig, action_directions, make_grasp
from cablekit.sim.scene import SceneConfig, build_scene, gripper_axes
from cablekit.sim.scene_layout import BOARD_CENTER


def _config(**kw) -> ExploreConfig:
    kw = {"flow": "oracle", **kw}  # the loop's mechanics, on exact flow
    return ExploreConfig(
        cables=1, max_grasps=2, width=320, height=180, interaction=TINY, seed=0, **kw
    )


@pytest.fixture(scope="module")
def explored(tmp_path_factory):
    root = tmp_path_factory.mktemp("explore")
    records = explore(root, _config())
    return root, records


def test_loop_writes_grouped_sequences(explored):
    root, records = explored
    assert len(records) == 1
    rec = records[0]
    assert rec.sequences == ["cable000_g0", "cable000_g1"]
    assert read_multigrasp(root / MULTIGRASP_FILE) == [["cable000_g0", "cable000_g1"]]
    for name in rec.sequences:
        folder = root / BUFFERS_DIR / name
        assert is_complete_sequence(folder)
        seq = read_sequence(folder)
        # approach 3 + grasp 2 + 2 actions x 9 + release 2 + retract 4 + target 1
        assert len(seq) == 30
        assert sorted(set(seq.actions.tolist())) == [-1, 0, 1]
        ann = read_annotation(root, name)
        assert ann is not None and ann.index == 29 and ann.mask.any()
        assert (folder / "ground_truth" / "cables.json").is_file()
        assert len(list((root / EXPLORATION_DIR / rec.name).glob(f"{name}_mcor_action*.png"))) == 2
    assert rec.grasps[0].source == "initial" and rec.grasps[1].source == "proposal"
    assert rec.stop_reason == "grasp limit"
    assert rec.config["method"] == "mcor"  # the oracle flow keeps the paper's MCor


def test_proposals_match_ground_truth(explored):
    root, records = explored
    rec = records[0]
    assert len(rec.proposals) >= 1
    assert all(p.step == 1 for p in rec.proposals)
    # every proposal before the executed one was unreachable; the last one was executed
    assert [p.executed for p in rec.proposals] == [False] * (len(rec.proposals) - 1) + [True]
    gt_dir = root / BUFFERS_DIR / rec.sequences[0] / "ground_truth"
    masks = [read_mask(p) for p in sorted(gt_dir.glob("instance_mask_*.png"))]
    labels = np.zeros(masks[0].shape, np.int32)
    for i, m in enumerate(masks):
        labels[m] = i + 1
    for p in rec.proposals:
        seg = np.zeros(labels.shape, bool)
        x, y, w, h = p.bbox
        seg[y : y + h, x : x + w] = read_mask(root / EXPLORATION_DIR / rec.name / p.mask_file)
        assert categorize_proposal(seg, p.reachable, labels, rec.target_cable + 1).value == (
            p.category
        )
    executed = rec.proposals[-1]
    assert executed.reachable and executed.reason == "reachable"
    # the fingers closed on the cable the proposal's segment lies on
    if executed.category == ProposalCategory.CORRECT_REACHABLE.value:
        assert rec.grasps[1].cable == rec.target_cable
    # D_min: the next grasp is at least 0.1 m from the first
    aims = np.array([g.aim for g in rec.grasps])
    assert np.linalg.norm(aims[1] - aims[0]) >= 0.1


def test_resume_keeps_finished_cables(explored):
    root, records = explored
    folder = root / BUFFERS_DIR / "cable000_g0"
    before = folder.stat().st_mtime_ns
    again = explore(root, _config())
    assert folder.stat().st_mtime_ns == before
    assert again[0].to_dict() == records[0].to_dict()
    assert [r.name for r in load_exploration(root)] == ["cable000"]


def test_rerun_with_other_settings_replaces_the_cable(explored, tmp_path):
    import shutil

    root, _ = explored
    copy = tmp_path / "copy"
    shutil.copytree(root, copy)
    one = ExploreConfig(
        cables=1, max_grasps=1, width=320, height=180, interaction=TINY, seed=0, flow="oracle"
    )
    records = explore(copy, one)
    assert records[0].sequences == ["cable000_g0"]
    assert not (copy / BUFFERS_DIR / "cable000_g1").exists()
    assert read_annotation(copy, "cable000_g1") is None
    assert read_multigrasp(copy / MULTIGRASP_FILE) == [["cable000_g0"]]


def test_report_files_and_counts(explored):
    root, records = explored
    out = root / "report"
    summary = write_exploration_report(root, out)
    for name in (
        "multigrasp.md",
        "table_vii.csv",
        "table_viii.csv",
        "fig5_grasps.png",
        "fig6_cable000.png",
        "multigrasp.json",
    ):
        assert (out / name).is_file(), name
    assert sum(summary["table_vii"]["all"].values()) == len(records[0].proposals)
    assert summary["grasps"] == 2
    assert [p["grasps"] for p in summary["fig5"]] == [1, 2]
    assert json.loads((out / "multigrasp.json").read_text())["cables"] == 1
    first = summary["table_viii"][0]
    assert first["grasps"] == "first" and first["threshold"] == 1
    assert first["precision"] > 0.5  # oracle flow: the votes lie on the explored cable


def test_cli_report_only_and_bad_arguments(explored, tmp_path, capsys):
    from cablekit.cli import main

    root, _ = explored
    assert main(["explore", "--out", str(root), "--report-only"]) == 0
    out = capsys.readouterr().out
    assert "explored 1 cables" in out and "1st grasp @ 1" in out
    assert main(["explore", "--out", str(tmp_path / "none"), "--report-only"]) == 2
    assert "no exploration/ folder" in capsys.readouterr().err
    assert main(["explore", "--out", str(tmp_path / "x"), "--grasps", "0"]) == 2
    assert "grasps: expected at least 1" in capsys.readouterr().err


def test_scaled_sampler_config():
    cfg = scaled_sampler_config(640)
    assert (cfg.window_px, cfg.min_area_px, cfg.max_area_px) == (20, 25, 300)
    assert cfg.min_distance == 0.1 and cfg.pose.min_points == 10
    full = scaled_sampler_config(1280)
    assert (full.window_px, full.min_area_px, full.pose.min_points) == (40, 100, 30)


# --- reachability --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def scene():
    s = build_scene(SceneConfig(width=64, height=36, cable_count=2), np.random.default_rng(3))
    s.settle(0.3)
    yield s
    s.close()


def _free_grasp(scene) -> Grasp:
    """A grasp on the middle of cable 0 whose approach no other cable crosses."""
    n = scene.cables[0].vertex_count
    for v in range(n // 3, n - n // 3):
        g = make_grasp(scene, 0, v)
        if check_reachability(scene, g, interaction=InteractionConfig()).reachable:
            return g
    pytest.fail("no free grasp on cable 0")


def _moved(grasp: Grasp, position) -> Grasp:
    return Grasp(
        grasp.cable, grasp.vertex, np.asarray(position, float), grasp.tangent, grasp.directions
    )


def test_reachability_accepts_a_free_point(scene):
    g = _free_grasp(scene)
    r = check_reachability(scene, g)
    assert r.reachable and r.reason == "reachable"


def test_reachability_rejects_outside_workspace(scene):
    g = _free_grasp(scene)
    far = _moved(g, g.position + np.array([0.9, 0.0, 0.0]))
    r = check_reachability(scene, far)
    assert not r.reachable and r.reason.startswith("out of reach")
    low = _moved(g, [g.position[0], g.position[1], 0.1])
    r = check_reachability(scene, low, ReachabilityConfig(max_reach=5.0))
    assert not r.reachable and r.reason.startswith("too low")


def test_reachability_rejects_a_point_behind_another_cable(scene):
    g = _free_grasp(scene)
    approach = scene.gripper.approach / np.linalg.norm(scene.gripper.approach)
    mid = scene.cables[1].vertex_count // 2
    other = scene.vertices(1)[mid]
    # 3 cm behind cable 1 as seen along the approach: its fingers would pass through cable 1
    behind = _moved(g, other + approach * 0.03)
    ignore_own = ReachabilityConfig(own_cable_exclusion=10.0)
    r = check_reachability(scene, behind, ignore_own)
    assert not r.reachable and r.reason == "approach collides with cable 1"
    # the same point moved 8 cm away from cable 1, across it, is clear of cable 1
    side = np.cross(approach, scene.tangent(1, mid))
    aside = _moved(behind, behind.position + side / np.linalg.norm(side) * 0.08)
    assert "cable 1" not in check_reachability(scene, aside, ignore_own).reason


def test_reachability_rejects_a_point_inside_the_board(scene):
    g = _free_grasp(scene)
    approach = scene.gripper.approach / np.linalg.norm(scene.gripper.approach)
    assert approach[1] > 0.99  # the approach is the board normal
    axes = gripper_axes(approach, g.tangent)
    cfg = ReachabilityConfig()
    assert static_collision(scene, g, axes, 0.1, cfg) is None
    # on the board's front face behind the free grasp: the finger tips would enter the board
    p = g.position.copy()
    p[1] = BOARD_CENTER[1] - 0.005
    assert static_collision(scene, _moved(g, p), axes, 0.1, cfg) == "board"


def test_action_directions_used_by_reachability(scene):
    g = _free_grasp(scene)
    d = action_directions(g.tangent, scene.camera, 2)
    assert np.allclose(g.directions, d)


def test_aligned_vote_images_register_earlier_grasps():
    targets = [np.zeros((5, 8, 3), np.uint8)] * 3
    m = np.zeros((5, 8), bool)
    m[2, 4] = True

    def shift(target, image):  # earlier targets show everything 1 px to the right
        f = np.zeros((*target.shape[:2], 2), np.float32)
        f[..., 0] = 1.0
        return f

    votes = aligned_vote_images(targets, [[m], [m], [m]], shift)
    assert [int(v.sum()) for v in votes] == [1, 2, 3]
    # grasp 3's own mask stays, the two earlier ones move 1 px left into its frame
    assert votes[2][2, 4] == 1 and votes[2][2, 3] == 2
