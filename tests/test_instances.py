"""Per-cable instances (cablekit.detect.cable_instances) and ``cablekit instances``."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from instances_scenes import HOLES_ONLY, draw_cables, perturb, random_scene, score

import cablekit.detect as detect
from cablekit.cli import main
from cablekit.detect.cable_instances import InstancesConfig, instances
from cablekit.detect.instances_overlay import instances_overlay
from cablekit.errors import InputError
from cablekit.io.instance_outputs import INSTANCES_KIND, write_label_png
from cablekit.io.outputs import is_cablekit_png

SHAPE = (300, 440)
X_LINES = [([(50, 50), (350, 250)], 7), ([(50, 250), (350, 50)], 7)]


def _loop_line() -> np.ndarray:
    """A cable crossing itself once: a prolate trochoid, entering and leaving the image."""
    t = np.linspace(-4.5, 4.5, 400)
    return np.column_stack([200 + 40 * t - 90 * np.sin(t), 150 + 90 * np.cos(t)])


def test_x_of_two_lines_gives_two_cables_that_match_their_lines():
    mask, truth = draw_cables(SHAPE, X_LINES)
    result = instances(mask)
    assert len(result.cables) == 2
    s = score(result.labels, truth, min_area=1)
    assert s.iou.min() >= 0.98
    assert len(result.crossings) == 1
    assert np.allclose(result.crossings[0].position, (200, 150), atol=3)
    assert result.crossings[0].labels == (1, 2)
    assert np.all(result.labels[mask] > 0)  # every mask pixel has a cable
    assert np.all(result.labels[~mask] == 0)


def test_each_cable_has_its_line_width_ends_and_spline():
    mask, _ = draw_cables(SHAPE, X_LINES)
    result = instances(mask)
    ends = {tuple(np.round(c.ends[np.argsort(c.ends[:, 0])]).ravel()) for c in result.cables}
    for (p0, p1), _ in X_LINES:
        near = [e for e in ends if np.hypot(e[0] - p0[0], e[1] - p0[1]) < 6]
        assert near and np.hypot(near[0][2] - p1[0], near[0][3] - p1[1]) < 6
    for c in result.cables:
        assert c.centre_line.shape[1] == 2 and len(c.centre_line) > 100
        assert abs(c.width - 7) <= 1.5
        assert c.leaves_image == (False, False) and not c.closed
        # the spline follows the drawn straight line within half a pixel
        a, b = c.ends
        pts = c.spline.sample(50)
        u = (b - a) / np.linalg.norm(b - a)
        d = np.abs(u[0] * (pts[:, 1] - a[1]) - u[1] * (pts[:, 0] - a[0]))
        assert d.max() < 0.5
        assert np.allclose(c.spline(np.array([0.0, 1.0])), c.ends, atol=1.5)


def test_a_loop_is_one_cable_crossing_itself():
    mask, truth = draw_cables(SHAPE, [(_loop_line(), 7)])
    result = instances(mask)
    assert len(result.cables) == 1
    assert score(result.labels, truth).iou[0] >= 0.98
    assert len(result.crossings) == 1 and result.crossings[0].labels == (1,)
    assert result.cables[0].leaves_image == (True, True)


def test_t_at_the_border_and_a_cable_ending_on_another():
    mask, truth = draw_cables(SHAPE, [([(0, 150), (439, 150)], 7), ([(200, 150), (200, 299)], 7)])
    result = instances(mask)
    assert len(result.cables) == 2
    assert score(result.labels, truth).iou.min() >= 0.95
    across, stem = sorted(result.cables, key=lambda c: -abs(c.ends[1, 0] - c.ends[0, 0]))
    assert across.leaves_image == (True, True)
    assert sorted(stem.leaves_image) == [
        False,
        True,
    ]  # ends on the other cable, leaves at the bottom


def test_shallow_crossing_and_side_by_side_cables_stay_two():
    shallow = [([(20, 100), (420, 160)], 7), ([(20, 160), (420, 100)], 7)]
    side = [([(20, 40), (150, 97), (300, 97), (420, 40)], 7),
            ([(20, 160), (150, 104), (300, 104), (420, 160)], 7)]  # fmt: skip
    for lines in (shallow, side):
        mask, truth = draw_cables(SHAPE, lines)
        result = instances(mask)
        assert len(result.cables) == 2
        assert score(result.labels, truth).iou.min() >= 0.95


def test_speck_and_blob_are_rejected_with_their_reason():
    mask, _ = draw_cables(SHAPE, X_LINES)
    mask[10:13, 400:403] = True  # 9 px speck
    cv2.circle(mask.view(np.uint8), (400, 250), 18, 1, -1)  # a blob, not a cable
    result = instances(mask)
    assert len(result.cables) == 2
    reasons = sorted(r.reason for r in result.rejected)
    assert reasons == ["not elongated", "speck"]
    speck = next(r for r in result.rejected if r.reason == "speck")
    assert speck.area == 9 and speck.bbox == (400, 10, 403, 13)
    assert np.all(result.labels[10:13, 400:403] == 0) and result.labels[250, 400] == 0


def test_holes_at_the_crossing_and_a_gap_change_nothing():
    mask, truth = draw_cables(SHAPE, X_LINES)
    holed = perturb(mask, truth, np.random.default_rng(0), HOLES_ONLY)
    assert (mask & ~holed).sum() == 30
    result = instances(holed)
    assert len(result.cables) == 2
    assert score(result.labels, truth).iou.min() >= 0.98
    line, truth1 = draw_cables(SHAPE, [([(20, 100), (420, 120)], 7)])
    line[:, 200:203] = False  # a 3-px cut
    result = instances(line)
    assert len(result.cables) == 1 and score(result.labels, truth1).iou[0] >= 0.98


def test_colour_gives_the_shared_pixels_to_the_cable_on_top():
    mask, truth = draw_cables(SHAPE, X_LINES)
    rgb = np.zeros((*SHAPE, 3), np.uint8)
    rgb[truth == 1] = (220, 40, 40)
    rgb[truth == 2] = (40, 200, 60)  # drawn last: on top
    plain = score(instances(mask).labels, truth).iou
    seen = score(instances(mask, rgb).labels, truth).iou
    assert seen.min() > plain.min() and seen.min() >= 0.995
    off = instances(mask, rgb, InstancesConfig(top_colour_difference=0))
    assert np.allclose(score(off.labels, truth).iou, plain)


def test_three_cables_of_three_widths_through_one_point():
    lines = [([(20, 20), (380, 280)], 5), ([(20, 280), (380, 20)], 9), ([(200, 0), (200, 299)], 6)]
    mask, truth = draw_cables(SHAPE, lines)
    result = instances(mask)
    assert len(result.cables) == 3
    assert score(result.labels, truth).iou.min() >= 0.97
    widths = sorted(c.width for c in result.cables)
    assert np.allclose(widths, [5, 6, 9], atol=1.5)


def test_random_scene_runs_and_labels_every_kept_pixel():
    mask, truth = random_scene(np.random.default_rng(3), (336, 448), counts=(3, 3))
    result = instances(mask)
    kept = mask.copy()
    for r in result.rejected:
        x0, y0, x1, y1 = r.bbox
        kept[y0:y1, x0:x1] = False
    assert np.all(result.labels[kept] > 0) and 1 <= len(result.cables) <= 8
    assert truth.max() == 3


def test_empty_mask_bad_input_and_the_callable_package_name():
    result = detect.instances(np.zeros(SHAPE, bool))
    assert len(result) == 0 and result.labels.dtype == np.uint16 and not result.labels.any()
    with pytest.raises(InputError, match="expected an \\(H, W\\) array"):
        instances(np.zeros((4, 4, 3)))
    with pytest.raises(InputError, match="to match the mask"):
        instances(np.ones((10, 40), bool), np.zeros((5, 5, 3), np.uint8))


def test_overlay_and_sixteen_bit_labels(tmp_path):
    mask, _ = draw_cables(SHAPE, X_LINES)
    result = instances(mask)
    picture = instances_overlay(np.zeros((*SHAPE, 3), np.uint8), result, "x.png")
    assert picture.shape[1:] == (SHAPE[1], 3) and picture.shape[0] > SHAPE[0]
    labels = np.arange(300 * 2, dtype=np.uint16).reshape(20, 30) % 300
    write_label_png(tmp_path / "l.png", labels)
    back = cv2.imread(str(tmp_path / "l.png"), cv2.IMREAD_UNCHANGED)
    assert back.dtype == np.uint16 and np.array_equal(back, labels)
    write_label_png(tmp_path / "s.png", result.labels)
    assert cv2.imread(str(tmp_path / "s.png"), cv2.IMREAD_UNCHANGED).dtype == np.uint8


def _scene_files(folder, names=("a", "b")):
    (folder / "img").mkdir(parents=True)
    (folder / "masks").mkdir()
    mask, truth = draw_cables(SHAPE, X_LINES)
    rgb = np.full((*SHAPE, 3), 30, np.uint8)
    rgb[truth == 1] = (40, 40, 220)
    rgb[truth == 2] = (60, 200, 40)
    for n in names:
        cv2.imwrite(str(folder / "img" / f"{n}.jpg"), rgb)
        cv2.imwrite(str(folder / "masks" / f"{n}.png"), mask.astype(np.uint8) * 255)


def test_command_writes_three_files_per_image(tmp_path, capsys):
    _scene_files(tmp_path)
    out = tmp_path / "out"
    argv = [
        "instances",
        str(tmp_path / "img"),
        "--mask",
        str(tmp_path / "masks"),
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    assert "wrote instances of 2 images (4 cables)" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == [
        f"{n}{s}" for n in "ab" for s in ("_cables.json", "_instances.png", "_overlay.png")
    ]
    labels = cv2.imread(str(out / "a_instances.png"), cv2.IMREAD_UNCHANGED)
    assert labels.dtype == np.uint8 and set(np.unique(labels)) == {0, 1, 2}
    doc = json.loads((out / "a_cables.json").read_text())
    assert doc["kind"] == INSTANCES_KIND and doc["size"] == [SHAPE[1], SHAPE[0]]
    cable = doc["cables"][0]
    assert {"label", "centre_line", "spline", "width_px", "ends", "leaves_image"} <= set(cable)
    assert len(cable["spline"]["control_points"]) >= 4 and len(doc["crossings"]) == 1
    assert is_cablekit_png(out / "a_overlay.png")
    assert main(argv) == 0  # its own files are replaced


def test_command_refuses_a_users_file_and_bad_input(tmp_path, capsys):
    _scene_files(tmp_path, names=("a",))
    out = tmp_path / "out"
    out.mkdir()
    (out / "a_cables.json").write_text('{"mine": true}')
    img, masks = str(tmp_path / "img"), str(tmp_path / "masks")
    assert main(["instances", img, "--mask", masks, "--out", str(out)]) == 2
    assert "not written by cablekit instances" in capsys.readouterr().err
    assert json.loads((out / "a_cables.json").read_text()) == {"mine": True}
    cv2.imwrite(str(out / "a_overlay.png"), np.zeros((4, 4), np.uint8))  # a user's PNG
    (out / "a_cables.json").unlink()
    assert main(["instances", img, "--mask", masks, "--out", str(out)]) == 2
    cv2.imwrite(str(tmp_path / "masks" / "a.png"), np.zeros((10, 10), np.uint8))
    assert main(["instances", img, "--mask", masks, "--out", str(tmp_path / "o2")]) == 2
    assert "mask is 10x10, but image a.jpg is 440x300" in capsys.readouterr().err
    assert main(["instances", str(tmp_path / "nope"), "--out", str(tmp_path / "o3")]) == 2
    assert main(["instances", img, "--mask", str(tmp_path / "none"), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("cablekit instances: error:") for line in err)
