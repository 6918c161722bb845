"""Mask training data closer to real photos: background folders, composed harnesses, depth of field."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from cablekit.errors import FormatError, InputError
from cablekit.sim.masks import (
    MaskDatasetConfig,
    generate_chunk,
    read_mask_dataset,
    write_mask_dataset,
)
from cablekit.sim.masks.backgrounds import background_photos, photo_texture
from cablekit.sim.masks.composite import compose_harness, draw_wire
from cablekit.sim.masks.photo import PhotoConfig, depth_of_field, photo_effects


@pytest.fixture
def backgrounds(tmp_path):
    """A background folder of two photos (a gradient and a checkerboard) and SOURCES.json."""
    folder = tmp_path / "bg"
    folder.mkdir()
    y, x = np.mgrid[0:120, 0:160]
    gradient = np.stack([x * 1.5, y * 2.0, np.full_like(x, 90)], -1).astype(np.uint8)
    checker = np.where(((x // 20) + (y // 20))[..., None] % 2 == 0, 230, 20).astype(np.uint8)
    cv2.imwrite(str(folder / "a.jpg"), gradient)
    cv2.imwrite(str(folder / "b.png"), np.repeat(checker, 3, axis=2))
    rows = [{"file": "a.jpg", "package": "p", "licences": ["CC0"]}, {"file": "b.png"}]
    (folder / "SOURCES.json").write_text(json.dumps(rows))
    return folder


def test_background_folder_lists_its_photos_and_refuses_bad_ones(backgrounds, tmp_path):
    assert [p.name for p in background_photos(backgrounds)] == ["a.jpg", "b.png"]
    with pytest.raises(InputError, match="not a background folder"):
        background_photos(tmp_path)
    (backgrounds / "SOURCES.json").write_text(json.dumps([{"file": "missing.jpg"}]))
    with pytest.raises(FormatError, match=r"1 missing files, e\.g\. missing\.jpg"):
        background_photos(backgrounds)
    (backgrounds / "SOURCES.json").write_text('{"file": 3}')
    with pytest.raises(FormatError, match="list of objects"):
        background_photos(backgrounds)


def test_photo_texture_is_a_seeded_crop_of_a_photo(backgrounds):
    photos = background_photos(backgrounds)
    a = photo_texture(np.random.default_rng(5), photos, 64)
    b = photo_texture(np.random.default_rng(5), photos, 64)
    assert a.shape == (64, 64, 3) and a.dtype == np.uint8
    np.testing.assert_array_equal(a, b)
    # every texture comes from one of the two photos: grey-blue gradient or black/white squares
    textures = [photo_texture(np.random.default_rng(s), photos, 64) for s in range(12)]
    blue = [t[..., 2].astype(float).mean() for t in textures]  # cv2 wrote BGR 90 as red
    assert any(abs(m - 90) < 8 for m in blue)
    assert any(t.std() > 60 or t.max() - t.min() > 150 for t in textures)


def test_depth_of_field_keeps_the_cable_sharp_and_blurs_the_rest():
    rng = np.random.default_rng(0)
    image = rng.uniform(0, 1, (60, 80, 3)).astype(np.float32)
    mask = np.zeros((60, 80), bool)
    mask[20:40, 30:50] = True
    out = depth_of_field(image, mask, 4.0)
    inner = np.zeros_like(mask)
    inner[23:37, 33:47] = True
    np.testing.assert_allclose(out[inner], image[inner], atol=1e-3)
    assert out[:10].std() < 0.25 * image[:10].std()


def test_depth_of_field_leaves_other_draws_unchanged():
    """The depth of field draws from a jumped stream: with it off the image is byte-equal."""
    rgb = np.full((40, 50, 3), 128, np.uint8)
    mask = np.zeros((40, 50), bool)
    off = PhotoConfig(depth_of_field_probability=0.0)
    a = photo_effects(rgb, np.random.default_rng(1), off, mask)
    b = photo_effects(rgb, np.random.default_rng(1), off)
    np.testing.assert_array_equal(a, b)
    always = PhotoConfig(depth_of_field_probability=1.0, jpeg_probability=0.0)
    c = photo_effects(rgb, np.random.default_rng(1), always, mask)
    d = photo_effects(rgb, np.random.default_rng(1), always)
    # a flat image blurred is the same flat image: the other effects drew the same numbers
    np.testing.assert_allclose(c.astype(int), d.astype(int), atol=1)


def test_lit_wire_is_brightest_on_its_highlight_and_labelled():
    canvas = np.zeros((40, 60, 3), np.float32)
    instances = np.zeros((40, 60), np.uint8)
    line = np.stack([np.linspace(0, 59, 100), np.full(100, 20.0)], 1)
    draw_wire(
        canvas, instances, 3, line, 10.0, (np.array([200.0, 0, 0]), None), (0.5, 0.5, 0.0, 0.0)
    )
    column = canvas[:, 30, 0]
    assert set(np.unique(instances)) == {0, 3}
    rows = np.flatnonzero(instances[:, 30])
    assert rows.min() == 15 and rows.max() == 25
    assert column[20] == pytest.approx(200.0, abs=1.0)  # centre: ambient + diffuse = 1
    assert column[15] < 0.6 * column[20]  # the edge: ambient only


def test_harness_scenes_are_seeded_and_their_mask_is_the_wires(backgrounds):
    config = MaskDatasetConfig(
        count=3, width=96, height=72, seed=9, scenes="harness", backgrounds=str(backgrounds)
    )
    a = generate_chunk(config, 0)
    b = generate_chunk(config, 0)
    for (_, sa), (_, sb) in zip(a, b, strict=True):
        np.testing.assert_array_equal(sa.rgb, sb.rgb)
        np.testing.assert_array_equal(sa.instances, sb.instances)
        assert sa.rgb.shape == (72, 96, 3) and 0.01 < sa.mask.mean() < 0.9
        assert sa.instances.max() >= 1
    rgb, instances = compose_harness(np.random.default_rng(2), 96, 72)
    assert rgb.shape == (72, 96, 3) and instances.any()


def test_backgrounds_change_only_the_photo_slots_and_are_recorded(backgrounds, tmp_path):
    plain = MaskDatasetConfig(count=2, width=64, height=48, seed=3)
    photo = MaskDatasetConfig(count=2, width=64, height=48, seed=3, backgrounds=str(backgrounds))
    unchanged = MaskDatasetConfig(
        count=2, width=64, height=48, seed=3, backgrounds=str(backgrounds), photo_share=0.0
    )
    ra, rb, rc = (generate_chunk(c, 0)[0][1] for c in (plain, photo, unchanged))
    np.testing.assert_array_equal(ra.instances, rb.instances)  # the same geometry
    np.testing.assert_array_equal(ra.rgb, rc.rgb)
    out = write_mask_dataset(tmp_path / "ds", photo)
    index = json.loads((out / "masks.json").read_text())
    assert [r["file"] for r in index["background_sources"]] == ["a.jpg", "b.png"]
    assert read_mask_dataset(out).count == 2
    with pytest.raises(InputError, match="photo_share"):
        MaskDatasetConfig(photo_share=1.5)
