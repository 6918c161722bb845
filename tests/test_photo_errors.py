"""Mask errors on labelled photos, by cable width, cable colour and background."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from cablekit.errors import InputError
from cablekit.evaluate.photo_errors import (
    COLOURS,
    ErrorCounts,
    LabelledPhoto,
    cable_widths,
    colour_classes,
    error_tables,
    read_labelled_photos,
    smooth_background,
)


def _scene() -> LabelledPhoto:
    """A grey photo with a red cable 7 px wide (rows 10-16) and a white one 15 px wide (rows
    40-54); the right half of the background is a fine checkerboard."""
    rgb = np.full((80, 100, 3), 120, np.uint8)
    y, x = np.mgrid[0:80, 0:100]
    checker = ((x // 2 + y // 2) % 2 == 0) & (x >= 50)
    rgb[checker] = 200
    truth = np.zeros((80, 100), bool)
    truth[10:17] = True
    truth[40:55] = True
    rgb[10:17] = (200, 20, 20)
    rgb[40:55] = (240, 240, 240)
    return LabelledPhoto("scene", rgb, truth)


def test_widths_are_those_of_the_cable_under_each_pixel():
    photo = _scene()
    widths = cable_widths(photo.truth)
    assert widths[13, 50] == pytest.approx(7.0, abs=1.0)
    assert widths[10, 50] == pytest.approx(7.0, abs=1.0)  # an edge pixel takes its cable's width
    assert widths[47, 50] == pytest.approx(15.0, abs=1.0)
    assert widths[30, 50] == 0.0


def test_colour_classes_and_smooth_background():
    photo = _scene()
    classes = colour_classes(photo.rgb)
    assert COLOURS[classes[13, 50]] == "red/orange"
    assert COLOURS[classes[47, 50]] == "white/grey"
    smooth = smooth_background(photo.rgb)
    assert smooth[30, 10] and not smooth[30, 80]


def test_counts_say_which_cable_was_missed_and_where_false_positives_are():
    photo = _scene()
    called = photo.truth.copy()
    called[40:55] = False  # the white cable missed
    called[25:35, 60:90] = True  # a false blob on the checkerboard
    counts = ErrorCounts.empty()
    counts.add(photo, called)
    # width bins <= 4, 4-8, 8-16, > 16: the red cable (7 px) found, the white one (15 px) missed
    np.testing.assert_array_equal(counts.width[:, 1], [0, 700, 0, 0])
    assert counts.width[1, 0] == 700 and counts.width[2, 0] == 1500
    assert counts.colour[COLOURS.index("white/grey")].tolist() == [1500, 0]
    assert counts.colour[COLOURS.index("red/orange")].tolist() == [700, 700]
    assert counts.background[0, 1] == 0 and counts.background[1, 1] == 300
    table = error_tables(counts)
    assert "| 8-16 px | 0.682 | 0.000 |" in table
    assert "| textured |" in table and "| 1.000 |" in table


def test_reading_a_folder_pairs_masks_by_stem(tmp_path):
    (tmp_path / "images").mkdir()
    (tmp_path / "masks").mkdir()
    photo = _scene()
    cv2.imwrite(str(tmp_path / "images" / "a.jpg"), photo.rgb[:, :, ::-1])
    cv2.imwrite(str(tmp_path / "masks" / "a.png"), np.where(photo.truth, 255, 0).astype(np.uint8))
    [read] = read_labelled_photos(tmp_path)
    assert read.name == "a" and read.truth.sum() == photo.truth.sum()
    cv2.imwrite(str(tmp_path / "images" / "b.jpg"), photo.rgb)
    with pytest.raises(InputError, match=r"b\.jpg: no mask"):
        read_labelled_photos(tmp_path)
