"""The pictures people look at: titled vote pictures, legends, axes fitted to the data."""

from __future__ import annotations

import numpy as np
import pytest

from cablekit.errors import InputError
from cablekit.evaluate.figures import beta_labels, f_beta_surface, new_figure
from cablekit.evaluate.multiview_figures import PAPER_FIG6, equal_aspect_3d, study_figure
from cablekit.grasp.overlay import SPLINE_COLOUR, legend_strip
from cablekit.interactive.display import (
    PICTURE_IMAGE_ORIGIN,
    contrasting_vote_overlay,
    picture_image,
    picture_zoom,
    vote_colours,
    vote_overlay_picture,
    votes_picture,
)
from cablekit.sim.masks.sheet import contact_sheet, sheet_grid
from cablekit.sim.preview import label_image


def _zoomed(image: np.ndarray, zoom: int) -> np.ndarray:
    return np.repeat(np.repeat(image, zoom, axis=0), zoom, axis=1)


def _votes() -> np.ndarray:
    votes = np.zeros((20, 32), np.uint16)
    votes[5:9, 4:20] = 1
    votes[6:8, 10:14] = 2
    return votes


def test_picture_zoom_never_shrinks():
    assert [picture_zoom(w) for w in (32, 320, 640, 1280)] == [20, 2, 1, 1]


def test_vote_colours_black_then_plasma():
    colours = vote_colours(2)
    assert colours.tolist()[0] == [0, 0, 0]
    assert colours.tolist()[2] == [240, 249, 33]  # plasma's yellow: every action voted
    assert len({tuple(c) for c in vote_colours(5)}) == 6  # one colour per count


def test_votes_picture_draws_each_count_in_its_colour_with_room_for_the_bar():
    votes = _votes()
    picture = votes_picture(votes, 2, "mcor")
    left, top = PICTURE_IMAGE_ORIGIN
    assert picture.shape == (top + 20 * 20 + 8, left + 32 * 20 + 120, 3)
    area = picture[top : top + 400, left : left + 640]
    np.testing.assert_array_equal(area, _zoomed(vote_colours(2)[votes], 20))
    # the colour bar right of the image holds the three count colours
    bar = picture[top : top + 400, left + 640 + 20 : left + 640 + 30].reshape(-1, 3)
    assert {tuple(c) for c in vote_colours(2).tolist()} <= {tuple(c) for c in bar.tolist()}
    with pytest.raises(InputError, match="expected an"):
        votes_picture(votes[None], 2)


def test_vote_overlay_picture_holds_the_overlay_and_gives_it_back():
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 255, (20, 32, 3)).astype(np.uint8)
    votes = _votes()
    grasp = np.zeros((20, 32), bool)
    grasp[6:8, 10:14] = True
    picture = vote_overlay_picture(rgb, votes, grasp, 2, "mcor", "seq")
    overlay, _ = contrasting_vote_overlay(rgb, votes, grasp, 2)
    left, top = PICTURE_IMAGE_ORIGIN
    np.testing.assert_array_equal(picture[top : top + 400, left : left + 640], _zoomed(overlay, 20))
    assert picture.shape[1] == left + 640 + left and picture.shape[0] > top + 400 + 40  # legend
    np.testing.assert_array_equal(picture_image(picture, (20, 32)), overlay)
    np.testing.assert_array_equal(picture_image(overlay, (20, 32)), overlay)  # older folders
    with pytest.raises(InputError, match="holds no 20x32 image"):
        picture_image(picture[:100], (20, 32))


def test_sheet_grid_follows_the_image_count():
    assert [sheet_grid(n, 8) for n in (1, 4, 8, 9, 32, 33)] == [
        (1, 1), (1, 4), (1, 8), (2, 5), (4, 8), (5, 7)
    ]  # fmt: skip
    with pytest.raises(InputError):
        sheet_grid(0, 8)


class _Dataset:
    """Four 40 x 30 images, each one grey level, the left half of each a cable."""

    width, height, count = 40, 30, 4

    def load(self, i):
        rgb = np.full((30, 40, 3), 50 + 40 * i, np.uint8)
        mask = np.zeros((30, 40), bool)
        mask[:, :20] = True
        return rgb, mask


def test_contact_sheet_of_four_images_has_no_black_cells():
    sheet = contact_sheet(_Dataset(), tile=40)
    assert sheet.shape == (2 * 30, 4 * 40, 3)  # one row of four photo-over-mask tiles
    for i in range(4):
        assert tuple(sheet[5, 40 * i + 30]) == (50 + 40 * i,) * 3  # the photo, not blank
        assert sheet[35, 40 * i + 5, 0] > sheet[35, 40 * i + 5, 1]  # the mask in red


def _study_rows():
    rows = []
    for traj, scale in (("linear", 1.0), ("circular", 0.5)):
        for method in ("epipolar", "same_parameter"):
            for n, err in ((2, 0.10), (5, 0.06), (15, 0.05)):
                rows.append({"trajectory": traj, "correspondence": method, "views": n,
                             "reproj_mean_px": scale * err, "mean_3d_mm": scale * 2 * err})  # fmt: skip
    return rows


def test_study_axes_fit_the_views_and_errors_studied():
    fig = study_figure(_study_rows())
    reprojection, error_3d = fig.axes[:2]
    for ax in (reprojection, error_3d):
        assert ax.get_xlim() == pytest.approx((2, 15))  # the largest view count studied
        assert [t for t in ax.get_xticks()] == [2, 5, 15]
    assert reprojection.get_ylim() == pytest.approx((0, 0.115))  # 15 % above 0.1 px
    assert PAPER_FIG6["linear"][2] > reprojection.get_ylim()[1]
    texts = [t.get_text() for t in reprojection.texts]
    assert texts == ["paper: 4.8 px"]  # at the top edge, above the 2-view point
    assert "2.8 px at 100 views" in reprojection.get_title()
    assert "0.5 mm target (above the axis)" in error_3d.get_title()


def test_equal_aspect_3d_gives_flat_cables_room():
    fig = new_figure(4, 4)
    ax = fig.add_subplot(projection="3d")
    points = np.array([[0.0, 0.0, 0.0], [200.0, 10.0, 30.0]])
    equal_aspect_3d(ax, points)
    spans = [np.ptp(lim) for lim in (ax.get_xlim(), ax.get_ylim(), ax.get_zlim())]
    assert spans == pytest.approx([200.0, 70.0, 70.0], rel=1e-6)  # 0.35 of the longest


def test_beta_labels_share_a_point_and_stay_apart():
    same = beta_labels({0.3: (0.0, 0.0), 0.4: (0.0, 0.0), 1.0: (0.0, 0.0)}, (0, 1.5, 0, 1))
    assert [(p, t) for p, t, _ in same] == [((0.0, 0.0), "β=0.3, 0.4, 1")]
    x, y = same[0][2]
    assert x == pytest.approx(0.06) and y == pytest.approx(0.04)  # inside the axes
    near = beta_labels({0.4: (0.3, 0.5), 0.5: (0.31, 0.5), 1.0: (0.32, 0.51)}, (0, 1, 0, 1))
    ys = sorted(at[1] for _, _, at in near)
    assert np.diff(ys) == pytest.approx([0.08, 0.08])
    fig = f_beta_surface(np.zeros((3, 3)), np.arange(3.0), np.arange(3.0), {0.4: (0, 0)}, "t")
    assert [t.get_text() for t in fig.axes[0].texts] == ["β=0.4"]


def test_legend_strip_wraps_its_entries():
    entries = [("line", SPLINE_COLOUR, "cable spline"), ("circle", (255, 0, 255), "endpoint")]
    wide = legend_strip(640, entries)
    assert wide.shape == (32, 640, 3)
    assert (wide.reshape(-1, 3) == SPLINE_COLOUR).all(axis=1).any()
    assert legend_strip(120, entries).shape == (56, 120, 3)  # one entry a row
    with pytest.raises(InputError, match="legend symbol"):
        legend_strip(100, [("star", (0, 0, 0), "x")])


def test_label_image_darkens_only_its_corner():
    rgb = np.full((120, 160, 3), 200, np.uint8)
    out = label_image(rgb, "first image")
    assert out.shape == rgb.shape and (rgb == 200).all()  # a copy
    assert out[2, 2].tolist() == [70, 70, 70]  # the dark box behind the text
    assert out[60:, 80:].tolist() == rgb[60:, 80:].tolist()  # the scene elsewhere untouched
    assert out[:20, :80].max() > 200  # white letters
