"""Bounded work and stated limits for any input.

The 2D model on wide or shattered masks, reconstruct's guards (masks, lenses,
camera matrices, positions, view count and size), image size and PNG checks
before decoding, cablekit's own temporaries, and the upper bounds of settings.
"""

from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from cablekit.camera import Camera
from cablekit.errors import CablekitError, FormatError, InputError

sys.path.insert(0, str(Path(__file__).parent))

from robustness_cases import _png_header_only, _write_multiview, cut_end


@pytest.fixture(scope="module")
def capture_dir(tmp_path_factory) -> Path:
    """The robustness harness's 5-view 160x120 capture of a red tube."""
    path = tmp_path_factory.mktemp("bounded") / "mv"
    _write_multiview(path)
    return path


def _copy_capture(capture_dir: Path, dst: Path, edit=None) -> Path:
    import shutil

    from cablekit.io.multiview import CAMERAS_FILE

    shutil.copytree(capture_dir, dst)
    if edit is not None:
        data = json.loads((dst / CAMERAS_FILE).read_text())
        edit(data)
        (dst / CAMERAS_FILE).write_text(json.dumps(data))
    return dst


def _camera(**k) -> Camera:
    fx = k.pop("fx", 150.0)
    return Camera(
        np.array([[fx, k.pop("skew", 0.0), k.pop("cx", 79.5)], [0, 150.0, 59.5], [0, 0, 1]]),
        160,
        120,
        np.asarray(k.pop("distortion", np.zeros(5))),
    )


# --- reconstruct's guards -------------------------------------------------------------------


def test_mask_of_all_255_is_refused_within_seconds(capture_dir, tmp_path):
    from cablekit.evaluate.reconstruction import reconstruct_capture
    from cablekit.io.multiview import read_multiview
    from cablekit.multiview.pipeline import ReconstructionConfig

    folder = _copy_capture(capture_dir, tmp_path / "mv")
    for path in (folder / "masks").glob("*.png"):
        cv2.imwrite(str(path), np.full((120, 160), 255, np.uint8))
    start = time.perf_counter()
    with pytest.raises(InputError, match=r"view 0: mask: it covers 100% of the image"):
        reconstruct_capture(read_multiview(folder), ReconstructionConfig())
    assert time.perf_counter() - start < 10.0  # it ran 480 s and took 18.5 GB before


def test_cable_mask_problem_names_what_no_cable_mask_is():
    from cablekit.multiview.masks import cable_mask_problem

    full = np.ones((120, 160), bool)
    assert cable_mask_problem(full) == (
        "it covers 100% of the image, a cable mask covers a thin band"
    )
    half = np.zeros((120, 160), bool)
    half[:, :80] = True  # 50 %: not "most", but no cable is 80 px wide here
    assert "px wide, wider than a cable (30 px)" in cable_mask_problem(half)
    checker = np.indices((120, 160)).sum(axis=0) % 2 == 1
    assert "widths long (1 px wide): speckle, not a cable" in cable_mask_problem(checker)
    band = np.zeros((120, 160), bool)
    band[58:62, 10:150] = True
    assert cable_mask_problem(band) is None
    assert cable_mask_problem(np.zeros((120, 160), bool)) is None


def test_distortion_no_real_lens_has_is_refused():
    from cablekit.io.multiview import distortion_problem

    stretch = distortion_problem(_camera(distortion=[1e6, 0, 0, 0, 0]))
    assert stretch == "it stretches radii more than 3 times within the image"
    folds = distortion_problem(_camera(distortion=[0, 0, 0, 0, -1e6]))
    assert folds == "the radial distortion folds back before the image corners (not invertible)"
    assert distortion_problem(_camera(distortion=[0, 0, 0.2, 0, 0])) == (
        "tangential coefficients above 0.1"
    )
    assert distortion_problem(_camera(distortion=[-0.1, 0.01, 0.001, 0, 0])) is None


def test_camera_matrix_of_no_real_camera_is_refused():
    from cablekit.io.multiview import intrinsics_problem

    assert intrinsics_problem(_camera()) is None
    assert intrinsics_problem(_camera(fx=1e30)) == (
        "focal lengths 1e+30, 150 px are outside 0.1..100 times the image's 160 px"
    )
    assert intrinsics_problem(_camera(fx=1e-30)).startswith("focal lengths 1e-30, 150 px")
    assert intrinsics_problem(_camera(fx=500.0)) == "the focal lengths differ more than 3 times"
    assert "small skew" in intrinsics_problem(_camera(skew=1e6))
    assert intrinsics_problem(_camera(cx=1e9)) == (
        "the principal point (1e+09, 59.5) is outside the image"
    )


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.update(version=10**30), r"version 1e\+30 is newer than 1"),
        (lambda d: d.update(version=-(10**30)), r"version: expected 1\.\.1, got -1e\+30"),
        (lambda d: d["intrinsics"].update(width=10**30), r"width: expected 1\.\.65535 px"),
        (lambda d: d["intrinsics"]["camera_matrix"][0].__setitem__(0, 10**30), "not a real camera"),
        (lambda d: d["intrinsics"].update(distortion=[1e6, 0, 0, 0, 0]), "no real lens"),
        (lambda d: d["views"][0]["world_T_camera"][0].__setitem__(3, 1e12), "more than 1000 m"),
        (lambda d: d.update(views=d["views"] * 41), r"205 views, more than reconstruct takes"),
        (lambda d: d.update(color_tolerance=10**30), r"color_tolerance: expected a colour"),
        (lambda d: d.update(ground_truth_centerline=[[1e30, 0, 0], [0, 0, 0]]), "1000 m out"),
    ],
    ids=[
        "version",
        "version-negative",
        "width",
        "focal",
        "lens",
        "position",
        "views",
        "tolerance",
        "ground-truth",
    ],
)
def test_cameras_json_out_of_range_is_refused(capture_dir, tmp_path, edit, message):
    from cablekit.io.multiview import read_multiview

    folder = _copy_capture(capture_dir, tmp_path / "mv", edit)
    with pytest.raises(FormatError, match=message):
        read_multiview(folder)


def test_views_above_the_pixel_limit_are_reduced_with_their_cameras(capture_dir):
    from cablekit.io.multiview import MAX_VIEW_PIXELS, read_multiview, reduce_view

    assert MAX_VIEW_PIXELS == 2048 * 2048
    capture = read_multiview(capture_dir, max_view_pixels=4800)  # 160x120 to 80x60
    assert capture.reduced == {i: (160, 120) for i in range(5)}
    cam = capture.cameras[0]
    assert (cam.width, cam.height) == (80, 60)
    assert capture.images[0].shape == (60, 80, 3) and capture.masks[0].shape == (60, 80)
    assert cam.fx == pytest.approx(75.0) and cam.K[0, 2] == pytest.approx(39.5)
    assert read_multiview(capture_dir).reduced == {}
    # a 12-megapixel view: 2364x1773, focal length scaled with it
    big = Camera.from_intrinsics(3750.0, 3750.0, 1999.5, 1499.5, 4000, 3000)
    image = np.zeros((3000, 4000, 3), np.uint8)
    small, reduced, mask = reduce_view(big, image, np.ones((3000, 4000), bool), MAX_VIEW_PIXELS)
    assert (small.width, small.height) == (2364, 1773) and reduced.shape == (1773, 2364, 3)
    assert small.fx == pytest.approx(3750.0 * 2364 / 4000) and mask.all()


# --- the 2D model's work --------------------------------------------------------------------


def test_a_wide_cable_is_modelled_on_a_reduced_mask():
    from cablekit.detect.model import cable_model_2d

    mask = np.zeros((400, 1200), bool)
    mask[150:250, 100:1100] = True  # 100 px wide, 1000 px long
    start = time.perf_counter()
    model = cable_model_2d(mask)
    assert time.perf_counter() - start < 10.0
    assert model.width == pytest.approx(100.0, abs=6.0)
    assert model.curve.length() == pytest.approx(1000.0, rel=0.03)
    ends = np.sort([model.curve(0.0)[0, 0], model.curve(1.0)[0, 0]])
    assert np.abs(ends - [99.5, 1099.5]).max() < 8.0
    assert abs(float(np.median(model.curve.sample(50)[:, 1])) - 199.5) < 2.0
    assert model.mask.shape == mask.shape and model.graph.labels.shape == mask.shape


def test_bridging_hundreds_of_pieces_stays_bounded():
    from cablekit.detect.bridge import BridgeConfig
    from cablekit.detect.model import cable_model_2d

    assert BridgeConfig().max_components == 16
    stripes = np.zeros((300, 640), bool)
    stripes[::3] = True  # 100 separate lines: each costs a 2D model when bridged
    start = time.perf_counter()
    cable_model_2d(stripes)
    assert time.perf_counter() - start < 15.0  # 5 s a view with every piece


def test_sampling_a_runaway_curve_is_bounded():
    from cablekit.detect.silhouette import MAX_CLOSEST_SAMPLES, closest_parameters
    from cablekit.detect.spline import MAX_RESAMPLED_POINTS, BSplineCurve, resample_polyline

    long = BSplineCurve(
        np.array([0, 0, 0, 0, 1, 1, 1, 1.0]),
        np.array([[0.0, 0.0], [1e9, 0.0], [2e9, 0.0], [3e9, 0.0]]),
    )
    _, fraction, _ = closest_parameters(long, np.array([[1.5e9, 10.0]]))
    assert MAX_CLOSEST_SAMPLES == 200_000 and fraction[0] == pytest.approx(0.5, abs=1e-4)
    line = resample_polyline(np.array([[0.0, 0.0], [1e12, 0.0]]), 1.0)
    assert len(line) == MAX_RESAMPLED_POINTS == 1_000_000


# --- images ---------------------------------------------------------------------------------


@pytest.fixture()
def png_file(tmp_path) -> Path:
    rng = np.random.default_rng(0)
    path = tmp_path / "rgb.png"
    cv2.imwrite(str(path), rng.integers(0, 255, (36, 64, 3), dtype=np.uint8))
    return path


def test_png_problems_are_named_before_decoding(png_file, tmp_path):
    from cablekit.io.images import png_problem

    data = png_file.read_bytes()
    assert png_problem(data) is None
    assert png_problem(data[:-12]) == "truncated (it ends before the PNG's IEND chunk)"
    assert png_problem(data[:30]) == "truncated (it ends inside the PNG's IHDR chunk)"
    flipped = bytearray(data)
    flipped[60] ^= 0xFF  # inside the image data
    assert png_problem(bytes(flipped)) == "damaged (the PNG's IDAT chunk fails its CRC check)"
    forged = _png_header_only(tmp_path / "forged.png", 4000, 3000).read_bytes()
    assert png_problem(forged) == "damaged (12 bytes of image data cannot hold 4000x3000 pixels)"


def test_images_above_50_megapixels_are_refused_from_their_header(tmp_path):
    from cablekit.io.images import MAX_IMAGE_PIXELS, read_image, read_image_rgb

    assert MAX_IMAGE_PIXELS == 50_000_000
    huge = _png_header_only(tmp_path / "huge.png", 30000, 30000)
    limit = r"huge\.png: 30000x30000 pixels, more than cablekit reads \(at most 50 megapixels\)"
    with pytest.raises(FormatError, match=limit):
        read_image_rgb(huge)
    over = _png_header_only(tmp_path / "over.png", 7100, 7100)
    with pytest.raises(FormatError, match="7100x7100 pixels"):
        read_image(over)
    with pytest.raises(FormatError, match=r"header gives an empty image \(0x10\)"):
        read_image(_png_header_only(tmp_path / "empty.png", 0, 10))


def test_jpeg_size_is_read_from_its_frame_header():
    from cablekit.io.images import image_size

    ok, buf = cv2.imencode(".jpg", np.zeros((37, 53, 3), np.uint8))
    assert ok and image_size(buf.tobytes()) == (53, 37)
    assert image_size(b"not an image") is None


def test_a_cut_png_gives_one_line_and_no_libpng_message(png_file):
    cut_end(png_file)
    code = (
        "import sys\n"
        "from cablekit.errors import FormatError\n"
        "from cablekit.io.images import read_image_rgb\n"
        "try:\n"
        f"    read_image_rgb({str(png_file)!r})\n"
        "except FormatError as exc:\n"
        "    print(exc)\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.stderr == ""  # libpng printed "libpng error: Read Error" here
    assert run.stdout.strip().endswith(
        "rgb.png: unreadable or corrupt image: truncated (it ends before the PNG's IEND chunk)"
    )


# --- temporaries ----------------------------------------------------------------------------


def _mark(folder: Path, pid: int, host: str | None = None) -> Path:
    from cablekit.io.outputs import TEMPORARY_KIND, TEMPORARY_OWNER_FILE

    folder.mkdir()
    mark = {"kind": TEMPORARY_KIND, "pid": pid, "host": host or socket.gethostname()}
    (folder / TEMPORARY_OWNER_FILE).write_text(json.dumps(mark))
    return folder


def test_only_cablekits_abandoned_temporaries_are_removed(tmp_path):
    from cablekit.io.images import temporary_folder

    dead = subprocess.Popen(["true"])
    dead.wait()
    out = tmp_path / "out"
    abandoned = _mark(tmp_path / ".out.abc.tmp", dead.pid)
    running = _mark(tmp_path / ".out.run.tmp", os.getpid())  # a cablekit still writing
    elsewhere = _mark(tmp_path / ".out.far.tmp", dead.pid, host="another-machine")
    unmarked = tmp_path / ".out.user.tmp"
    unmarked.mkdir()
    other_name = _mark(tmp_path / ".other.abc.tmp", dead.pid)
    new = temporary_folder(out)
    assert not abandoned.exists()
    assert running.is_dir() and elsewhere.is_dir() and unmarked.is_dir() and other_name.is_dir()
    assert new.name.startswith(".out.") and new.name.endswith(".tmp")


def test_a_marked_atomic_file_leaves_nothing_and_is_recognised_when_killed(tmp_path):
    from cablekit.io.images import atomic_path
    from cablekit.io.outputs import TEMPORARY_OWNER_FILE, is_abandoned_temporary

    target = tmp_path / "rec.rrd"
    with atomic_path(target, marked=True) as tmp:
        assert tmp.name == "rec.rrd" and (tmp.parent / TEMPORARY_OWNER_FILE).is_file()
        assert not is_abandoned_temporary(tmp.parent)  # this process owns it
        tmp.write_bytes(b"RRF2")
    assert target.read_bytes() == b"RRF2"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec.rrd"]


# --- settings' upper bounds -----------------------------------------------------------------


def _settings():
    from cablekit.action_detection import ActionDetectionConfig
    from cablekit.detect.learned.model import InferenceConfig
    from cablekit.flow.opencv import DISConfig
    from cablekit.interactive.config import SegmentationConfig
    from cablekit.limits import check_threads
    from cablekit.sequence import ImageCrop
    from cablekit.train.config import TrainConfig

    return [
        (lambda: check_threads(257), r"--threads: expected 1\.\.256 threads, got 257"),
        (lambda: InferenceConfig(threads=100000), r"expected 1\.\.256 threads"),
        (lambda: ImageCrop((0, 0), (10, 10), 9.0), "at most 8"),
        (lambda: ImageCrop((70000, 0), (10, 10)), "at most 65535"),
        (lambda: ActionDetectionConfig(rest_speed=1e308), "--rest-speed: expected a gripper speed"),
        (lambda: SegmentationConfig(r2_min=2.0), r"r2_min: expected a value in \[0, 1\]"),
        (lambda: SegmentationConfig(arm_margin=1e9), "arm_margin: expected at most 100 pixels"),
        (lambda: SegmentationConfig(tau_n=1e308), "tau_n: expected at most 10000 pixels"),
        (lambda: SegmentationConfig(delta_g=1e308), "up to 1, got"),
        (lambda: DISConfig(upscale=100.0), "at most 4"),
        (lambda: TrainConfig(learning_rate=math.nan), "--lr: expected a learning rate"),
        (lambda: TrainConfig(batch=100000), "--batch: expected at most 256 crops"),
        (lambda: TrainConfig(seed=-1), r"--seed: expected 0\.\.4294967295"),
    ]


def test_settings_beyond_their_bounds_are_refused():
    for make, message in _settings():
        with pytest.raises(InputError, match=message):
            make()


@pytest.mark.parametrize(("name", "storage", "message"), [
    ("x.bag", "mcap", "a .bag name is read as a ROS 1 bag"),
    ("x.mcap", "ros1", "--storage ros1 writes a ROS 1 bag file: name it FILE.bag"),
])  # fmt: skip
def test_bag_names_match_their_storage(tmp_path, name, storage, message):
    pytest.importorskip("rosbags")
    from cablekit.io.bags_write import open_bag_writer

    with pytest.raises(CablekitError, match=message), open_bag_writer(tmp_path / name, storage):
        pass
    assert list(tmp_path.iterdir()) == []
