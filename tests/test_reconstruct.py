"""``cablekit reconstruct``: the multi-view input format, the pipeline, the CLI (no rendering)."""

import json

import cv2
import numpy as np
import pytest

from cablekit.camera import Camera
from cablekit.cli import main
from cablekit.errors import FormatError
from cablekit.io.multiview import (
    CAMERAS_FILE,
    MultiviewCapture,
    read_multiview,
    read_ply_polyline,
    write_multiview,
)
from cablekit.multiview.metrics import shape_error
from cablekit.multiview.pipeline import detect_views, reconstruct
from cablekit.multiview.trajectory import LinearTrajectory, look_at, rotation_about_axis

CAM = Camera.from_intrinsics(610.0, 610.0, 319.5, 239.5, 640, 480)
RADIUS = 0.003


def centre_line(n: int = 600) -> np.ndarray:
    s = np.linspace(-0.1, 0.1, n)
    return np.column_stack(
        [s, 0.02 * np.cos(np.pi * s / 0.2), 0.2 - 0.03 * np.cos(np.pi * s / 0.2)]
    )


def tube_mask(camera: Camera, points: np.ndarray) -> np.ndarray:
    """The image of a tube of radius RADIUS around the points, drawn segment by segment."""
    uv, z = camera.project(points)
    mask = np.zeros((camera.height, camera.width), np.uint8)
    for a, b, za in zip(uv[:-1], uv[1:], z[:-1], strict=True):
        r = camera.fx * RADIUS / za
        pa, pb = np.round(a * 16).astype(int), np.round(b * 16).astype(int)
        cv2.line(mask, tuple(pa), tuple(pb), 1, thickness=max(1, round(2 * r)), shift=4)
    return mask.astype(bool)


def synthetic_capture(n: int = 6, with_masks: bool = True) -> MultiviewCapture:
    ref = look_at([0, 0, 0.48], [0, 0, 0.18], [0, 1, 0])
    poses = list(LinearTrajectory(ref).poses(n))
    poses.append(rotation_about_axis([0, 0, 0.18], [1, 0, 0], np.deg2rad(60)) @ ref)
    truth = centre_line()
    cams = [CAM.with_pose(T) for T in poses]
    masks = [tube_mask(c, truth) for c in cams]
    images = [
        np.where(m[..., None], np.array([190, 40, 35], np.uint8), np.uint8(215)) for m in masks
    ]
    held = np.zeros(len(cams), dtype=bool)
    held[-1] = True
    return MultiviewCapture(
        cameras=cams,
        images=[im.astype(np.uint8) for im in images],
        masks=masks if with_masks else [None] * len(cams),
        held_out=held,
        cable_color=(190, 40, 35),
        ground_truth=truth,
    )


@pytest.fixture(scope="module")
def input_dir(tmp_path_factory):
    path = tmp_path_factory.mktemp("mv") / "capture"
    write_multiview(path, synthetic_capture())
    return path


def test_write_read_round_trip(input_dir):
    original = synthetic_capture()
    back = read_multiview(input_dir)
    assert len(back.cameras) == 7
    np.testing.assert_allclose(back.cameras[3].world_T_camera, original.cameras[3].world_T_camera)
    np.testing.assert_allclose(back.cameras[0].K, CAM.K)
    np.testing.assert_array_equal(back.masks[2], original.masks[2])
    np.testing.assert_array_equal(back.images[1], original.images[1])
    assert back.held_out.tolist() == [False] * 6 + [True]
    assert back.cable_color == (190, 40, 35)
    np.testing.assert_allclose(back.ground_truth, original.ground_truth)


def test_pipeline_on_drawn_tubes_is_sub_millimetre():
    cap = synthetic_capture()
    models = detect_views(cap.images, cap.masks)
    result = reconstruct(cap.cameras, models, cap.held_out)
    err = shape_error(result.estimate.spline, cap.ground_truth)
    assert err.mean < 0.3e-3
    assert result.estimate.summary.mean < 0.5
    assert result.used_views.tolist() == [0, 1, 2, 3, 4, 5]
    assert np.nanmean(result.held_out_errors[0]) < 1.0
    np.testing.assert_allclose(result.estimate.grasp.position[0], 0.0, atol=2e-3)


def test_colour_threshold_replaces_missing_masks():
    cap = synthetic_capture(with_masks=False)
    from cablekit.detect.mask import ColorThreshold
    from cablekit.multiview.masks import MaskSourceConfig
    from cablekit.multiview.pipeline import ReconstructionConfig

    cfg = ReconstructionConfig(
        threshold=ColorThreshold(cap.cable_color), masks=MaskSourceConfig("colour")
    )
    models = detect_views(cap.images, cap.masks, cfg)
    result = reconstruct(cap.cameras, models, cap.held_out, cfg)
    assert shape_error(result.estimate.spline, cap.ground_truth).mean < 0.3e-3


def test_learned_masks_replace_missing_masks_by_default():
    cap = synthetic_capture(with_masks=False)
    models = detect_views(cap.images, cap.masks)  # the shipped model, hysteresis 0.15 / 0.5
    result = reconstruct(cap.cameras, models, cap.held_out)
    # 0.67 mm with the shipped model (test IoU 0.36-0.43 on its own simulated photos)
    assert shape_error(result.estimate.spline, cap.ground_truth).mean < 1.5e-3
    assert result.check.confidence in ("high", "medium", "low")


def test_cli_reconstruct_writes_spline_ply_grasp_and_figures(input_dir, tmp_path, capsys):
    out = tmp_path / "rec"
    assert main(["reconstruct", str(input_dir), "--out", str(out)]) == 0
    for name in (
        "reconstruction.json",
        "spline.json",
        "centerline.ply",
        "shape.png",
        "reprojection.png",
    ):
        assert (out / name).is_file(), name
    report = json.loads((out / "reconstruction.json").read_text())
    assert report["correspondence"] == "epipolar"
    assert report["alternative"]["correspondence"] == "same_parameter"
    assert report["ground_truth"]["mean_mm"] < 0.3
    assert report["reprojection"]["mean_px"] < 0.5
    assert report["held_out"][0]["view"] == 6
    spline = json.loads((out / "spline.json").read_text())
    assert spline["degree"] == 3
    assert len(spline["knots"]) == len(spline["control_points"]) + 4
    ply = read_ply_polyline(out / "centerline.ply")
    assert ply.shape == (200, 3)
    assert abs(report["grasp"]["position"][0]) < 2e-3
    assert "3D error vs ground truth" in capsys.readouterr().out
    check = report["self_check"]
    assert check["confidence"] == "high" and check["warnings"] == []
    assert [v["view"] for v in check["views"]] == [0, 1, 2, 3, 4, 5]
    assert all(v["coverage"] > 0.95 and v["chamfer_px"] < 1.0 for v in check["views"])
    assert report["views_not_oriented"] == []
    # a second run replaces the first result
    assert main(["reconstruct", str(input_dir), "--out", str(out), "--no-figures"]) == 0
    assert not (out / "shape.png").exists()


def test_cli_refuses_to_overwrite_a_foreign_folder(input_dir, tmp_path, capsys):
    out = tmp_path / "precious"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    assert main(["reconstruct", str(input_dir), "--out", str(out), "--no-figures"]) == 2
    assert "refusing to replace" in capsys.readouterr().err
    assert (out / "notes.txt").read_text() == "keep me"


def _edit_cameras(src, dst, edit):
    import shutil

    shutil.copytree(src, dst)
    data = json.loads((dst / CAMERAS_FILE).read_text())
    edit(data)
    (dst / CAMERAS_FILE).write_text(json.dumps(data))
    return dst


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda d: d["views"][1].pop("world_T_camera"),
            r"views\[1\]: missing key 'world_T_camera'",
        ),
        (lambda d: d["views"][0].update(world_T_camera=np.eye(4)[:3].tolist()), r"shape \(4, 4\)"),
        (lambda d: d["views"][2]["world_T_camera"][0].__setitem__(0, 2.0), "not a rotation"),
        (lambda d: d["views"][0].update(image="images/nope.png"), "does not exist"),
        (lambda d: d["intrinsics"].update(width=320), "image is 640x480"),
        (lambda d: d.update(views=d["views"][:1]), "at least 2 views"),
        (lambda d: d.update(format="something-else"), "expected 'cablekit-multiview'"),
        (lambda d: d.update(color_tolerance="a lot"), "color_tolerance: expected a finite number"),
        (lambda d: d.update(version="one"), "version: expected an integer, got 'one'"),
        (lambda d: d.update(version=1.5), "version: expected an integer"),
        (lambda d: d["views"][0].update(held_out="yes"), r"views\[0\] held_out: expected true"),
        (lambda d: d["intrinsics"].update(width="640"), "width: expected an integer"),
        (lambda d: d.update(ground_truth_centerline="abc"), "ground_truth_centerline"),
        (lambda d: d.update(cable_color=[300, 0, 0]), "cable_color: expected 3 values in 0..255"),
    ],
)
def test_bad_input_folders_give_one_line_errors(input_dir, tmp_path, edit, message):
    bad = _edit_cameras(input_dir, tmp_path / "bad", edit)
    with pytest.raises(FormatError, match=message):
        read_multiview(bad)


def test_cli_views_without_masks_get_learned_masks_or_need_a_colour(input_dir, tmp_path, capsys):
    def unmask(d):
        for v in d["views"]:
            v.pop("mask")
        d.pop("cable_color")

    bare = _edit_cameras(input_dir, tmp_path / "bare", unmask)
    args = ["reconstruct", str(bare), "--no-figures", "--out"]
    assert main([*args, str(tmp_path / "c"), "--masks", "colour"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--masks colour" in err and "cable_color" in err and "\n" not in err
    assert main([*args, str(tmp_path / "l")]) == 0
    assert "7 without a mask: learned masks" in capsys.readouterr().err
    report = json.loads((tmp_path / "l" / "reconstruction.json").read_text())
    assert report["settings"]["masks"] == "learned"
    assert report["masks_computed"] == [0, 1, 2, 3, 4, 5, 6]
    assert report["ground_truth"]["mean_mm"] < 1.5
    assert main([*args, str(tmp_path / "t"), "--masks", "truth"]) == 2
    assert "with CAPTURE" in capsys.readouterr().err


def test_cli_bad_input_is_one_line_on_stderr(tmp_path, capsys):
    assert main(["reconstruct", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("cablekit reconstruct: error:") and "\n" not in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("edit", ["rotate", "permute"])
def test_cli_flipped_or_permuted_poses_give_a_clean_result(input_dir, tmp_path, capsys, edit):
    def change(d):
        poses = [np.array(v["world_T_camera"]) for v in d["views"]]
        if edit == "rotate":  # every camera turned 180 degrees about its x axis
            poses = [T @ np.diag([1.0, -1.0, -1.0, 1.0]) for T in poses]
        else:
            poses = [poses[k] for k in (3, 0, 5, 1, 6, 2, 4)]
        for v, T in zip(d["views"], poses, strict=True):
            v["world_T_camera"] = T.tolist()

    bad = _edit_cameras(input_dir, tmp_path / "bad", change)
    code = main(["reconstruct", str(bad), "--out", str(tmp_path / "o"), "--no-figures"])
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    if code == 0:  # a result that says it is wrong
        report = json.loads((tmp_path / "o" / "reconstruction.json").read_text())
        assert report["self_check"]["confidence"] == "low"
        assert "warning:" in captured.err
    else:
        assert code == 2 and len(captured.err.strip().splitlines()) == 1


def test_cli_checks_the_output_folder_before_computing(input_dir, tmp_path, capsys):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    for out in (blocker / "below", blocker):
        assert main(["reconstruct", str(input_dir), "--out", str(out), "--no-figures"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "reconstruct:" in err and "views from" not in err
    assert blocker.read_text() == "x"
