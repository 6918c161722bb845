"""The mask-scene generator: determinism, masks that match the rendering, curves, photo effects."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

from cablekit.camera import Camera
from cablekit.errors import FormatError, InputError
from cablekit.sim.masks import (
    MaskDatasetConfig,
    curves,
    generate_chunk,
    read_mask_dataset,
    tubes,
    write_mask_dataset,
)
from cablekit.sim.masks.layout import Light, MaskLayout, Primitive, cable_primitives, look_at
from cablekit.sim.masks.photo import photo_effects
from cablekit.sim.masks.renderer import MaskRenderer, MaskRenderSettings

W, H = 96, 72


def _top_down_camera() -> Camera:
    cam = Camera.from_intrinsics(80.0, 80.0, (W - 1) / 2, (H - 1) / 2, W, H)
    return cam.with_pose(look_at(np.array([0.0, -0.001, 0.5]), np.zeros(3), 0.0))


def _flat(kind, size, position, rgba, label=0) -> Primitive:
    return Primitive(
        kind,
        np.asarray(size, float),
        np.asarray(position, float),
        np.eye(3),
        np.asarray(rgba, float),
        specular=0.0,
        shininess=0.0,
        emission=1.0,
        label=label,
    )


def _layout(primitives) -> MaskLayout:
    light = Light(
        np.array([0, 0, 2.0]),
        np.array([0, 0, -1.0]),
        np.full(3, 0.3),
        np.full(3, 0.3),
        np.zeros(3),
        directional=True,
    )
    return MaskLayout(_top_down_camera(), primitives, [light], [], shadows=False, cable_count=1)


@pytest.fixture(scope="module")
def renderer():
    with MaskRenderer(W, H) as r:
        yield r


def test_mask_matches_rendered_cable_and_occluder(renderer):
    table = _flat("plane", (2, 2, 0.1), (0, 0, 0), (1, 1, 1, 1))
    x = np.linspace(-0.4, 0.4, 40)
    line = np.column_stack([x, np.zeros_like(x), np.full_like(x, 0.01)])
    rng = np.random.default_rng(0)
    cable = cable_primitives(rng, line, 0.01, label=1)
    for p in cable:
        p.rgba, p.emission, p.specular = np.array([1.0, 0, 0, 1]), 1.0, 0.0
    box = _flat("box", (0.04, 0.1, 0.05), (0.1, 0, 0.05), (0, 0, 1, 1))
    rgb, instances = renderer.render(_layout([table, *cable, box]))
    assert rgb.shape == (H, W, 3) and instances.dtype == np.uint8
    mask = instances > 0
    red = (rgb[..., 0] > 150) & (rgb[..., 1] < 80) & (rgb[..., 2] < 80)
    assert mask.sum() > 150
    # the mask is exactly the red pixels: cable colour inside, none outside
    assert (red & mask).sum() / mask.sum() > 0.97
    assert (red & ~mask).sum() <= 2
    # the box hides the cable: its pixels are blue and not in the mask
    blue = (rgb[..., 2] > 150) & (rgb[..., 0] < 80)
    assert blue.sum() > 100 and not (blue & mask).any()
    assert set(np.unique(instances)) == {0, 1}


def test_chunk_is_deterministic_and_seed_dependent():
    config = MaskDatasetConfig(count=2, width=W, height=H, seed=3)
    a = generate_chunk(config, 0)
    b = generate_chunk(config, 0)
    assert [i for i, _ in a] == [0, 1]
    for (_, sa), (_, sb) in zip(a, b, strict=True):
        np.testing.assert_array_equal(sa.rgb, sb.rgb)
        np.testing.assert_array_equal(sa.instances, sb.instances)
    other = generate_chunk(MaskDatasetConfig(count=1, width=W, height=H, seed=4), 0)
    assert not np.array_equal(other[0][1].rgb, a[0][1].rgb)


def test_dataset_folder_round_trip(tmp_path):
    out = tmp_path / "masks"
    write_mask_dataset(out, MaskDatasetConfig(count=3, width=64, height=48, seed=7, chunk=2))
    ds = read_mask_dataset(out)
    assert (ds.count, ds.width, ds.height, ds.seed) == (3, 64, 48, 7)
    rgb, mask = ds.load(2)
    assert rgb.shape == (48, 64, 3) and mask.shape == (48, 64) and mask.dtype == bool
    # the folder is ours now: writing again replaces it; a foreign folder is refused
    write_mask_dataset(out, MaskDatasetConfig(count=1, width=64, height=48, seed=7))
    assert read_mask_dataset(out).count == 1
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "keep.txt").write_text("mine")
    with pytest.raises(InputError, match="refusing"):
        write_mask_dataset(foreign, MaskDatasetConfig(count=1, width=64, height=48))
    assert (foreign / "keep.txt").read_text() == "mine"
    with pytest.raises(FormatError, match=r"masks\.json"):
        read_mask_dataset(foreign)


def test_capsule_chain_joins_points():
    pts = np.array([[0.0, 0, 0], [0.1, 0, 0], [0.1, 0.2, 0]])
    centers, rotations, half = curves.capsule_chain(pts)
    np.testing.assert_allclose(centers, [[0.05, 0, 0], [0.1, 0.1, 0]])
    np.testing.assert_allclose(half, [0.05, 0.1])
    np.testing.assert_allclose(rotations[0][:, 2], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(rotations[1][:, 2], [0, 1, 0], atol=1e-12)
    for R in rotations:
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)


def test_crossing_cable_is_lifted_onto_the_lower_one():
    x = np.linspace(-0.2, 0.2, 81)
    a = np.column_stack([x, np.zeros_like(x), np.full_like(x, 0.005)])
    b = np.column_stack([np.zeros_like(x), x, np.full_like(x, 0.003)])
    lower, upper = curves.lift_crossings([a, b], [0.005, 0.003])
    np.testing.assert_array_equal(lower, a)
    middle = np.argmin(np.abs(x))
    assert upper[middle, 2] == pytest.approx(0.005 + 0.005 + 0.003, abs=1e-9)
    assert upper[0, 2] == pytest.approx(0.003)


def test_photo_effects_keep_shape_and_are_seeded():
    rgb = np.full((40, 50, 3), 128, np.uint8)
    a = photo_effects(rgb, np.random.default_rng(1))
    b = photo_effects(rgb, np.random.default_rng(1))
    assert a.shape == rgb.shape and a.dtype == np.uint8
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, photo_effects(rgb, np.random.default_rng(2)))


def test_bad_sizes_are_refused():
    with pytest.raises(InputError, match="--count"):
        MaskDatasetConfig(count=0)
    with pytest.raises(InputError, match="--width/--height"):
        MaskDatasetConfig(width=8)


def test_simplify_chain_keeps_corners_breaks_and_the_tolerance():
    line = np.column_stack([np.linspace(0, 1, 11), np.zeros(11), np.zeros(11)])
    assert curves.simplify_chain(line, np.full(11, 1e-6)).tolist() == [0, 10]
    assert curves.simplify_chain(line, np.full(11, 1e-6), np.array([4])).tolist() == [0, 4, 10]
    corner = np.array([[0.0, 0, 0], [0.5, 0, 0], [1, 0, 0], [1, 0.5, 0], [1, 1, 0]])
    assert curves.simplify_chain(corner, np.full(5, 0.01)).tolist() == [0, 2, 4]
    # a quarter circle of radius 1 m, 201 points: chords within the tolerance, far fewer points
    a = np.linspace(0, np.pi / 2, 201)
    arc = np.column_stack([np.cos(a), np.sin(a), np.zeros_like(a)])
    kept = curves.simplify_chain(arc, np.full(201, 1e-3))
    # a chord spanning angle t deviates 1 - cos(t / 2) from the arc: <= 1 mm needs t <= 0.0894
    assert 17 <= len(kept) <= 40 and kept[0] == 0 and kept[-1] == 200
    for i, j in itertools.pairwise(kept):
        d, _, _ = curves.interval_sq_distances(arc, np.array([i]), np.array([j]))
        assert np.sqrt(d).max(initial=0.0) <= 1e-3
    # no tolerance: every point stays
    assert len(curves.simplify_chain(arc, np.zeros(201))) == 201


def test_cable_primitives_simplified_without_merging_stripes():
    x = np.linspace(-0.2, 0.2, 81)
    line = np.column_stack([x, np.zeros_like(x), np.full_like(x, 0.005)])
    full = cable_primitives(np.random.default_rng(0), line, 0.005, label=2)
    short = cable_primitives(np.random.default_rng(0), line, 0.005, 2, np.full(81, 1e-4))
    assert len(full) == 80 and all(p.label == 2 for p in short)
    colours = {tuple(p.rgba) for p in full}
    assert {tuple(p.rgba) for p in short} == colours
    # seed 0 draws a striped cable: 40 runs of 2 capsules; one capsule per run on a line
    runs = 1 + sum(not np.array_equal(a.rgba, b.rgba) for a, b in itertools.pairwise(full))
    assert runs == 40 and len(short) == runs
    total = sum(2 * p.size[2] for p in short)
    assert total == pytest.approx(0.4)


def test_jobs_give_the_same_bytes(tmp_path):
    config = MaskDatasetConfig(count=3, width=64, height=48, seed=11, chunk=1)
    write_mask_dataset(tmp_path / "one", config, jobs=1)
    write_mask_dataset(tmp_path / "two", config, jobs=2)
    files = sorted(p.relative_to(tmp_path / "one") for p in (tmp_path / "one").rglob("*.png"))
    assert len(files) == 9
    for name in files:
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes()


def test_tube_mesh_geometry():
    line = np.column_stack([np.linspace(0, 0.4, 5), np.zeros(5), np.zeros(5)])
    vertices, normals = tubes.tube_vertices(line, 0.1, rings=8, sides=6)
    assert vertices.shape == normals.shape == (48, 3)
    ring = vertices.reshape(8, 6, 3)
    np.testing.assert_allclose(np.hypot(ring[:5, :, 1], ring[:5, :, 2]), 0.1, atol=1e-6)
    np.testing.assert_allclose(ring[:5, :, 0], np.repeat(line[:, :1], 6, 1), atol=1e-6)
    np.testing.assert_array_equal(ring[5:], np.repeat(ring[4:5], 3, 0))  # unused rings collapse
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-6)
    faces = tubes.tube_faces(8, 6)
    assert faces.shape == (2 * 7 * 6, 3) and faces.max() == 47
    # every non-degenerate triangle faces outwards
    a, b, c = (vertices[faces[:, k]].astype(float) for k in range(3))
    n = np.cross(b - a, c - a)
    centre = (a + b + c) / 3
    outward = centre - np.column_stack([centre[:, 0], np.zeros((len(centre), 2))])
    big = np.linalg.norm(n, axis=1) > 1e-9
    assert big.sum() == 2 * 4 * 6 and np.all(np.einsum("ij,ij->i", n[big], outward[big]) > 0)
    # frames of a helix stay perpendicular to the line and of unit length
    t = np.linspace(0, 6 * np.pi, 200)
    helix = np.column_stack([np.cos(t), np.sin(t), 0.1 * t])
    u, v = tubes.ring_frames(helix)
    tangent = np.gradient(helix, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    assert np.abs(np.einsum("ij,ij->i", u, tangent)).max() < 0.02
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=0.02)


def _red_cable_scene(tubes_on: bool):
    table = _flat("plane", (2, 2, 0.1), (0, 0, 0), (1, 1, 1, 1))
    x = np.linspace(-0.4, 0.4, 40)
    line = np.column_stack([x, 0.05 * np.sin(8 * x), np.full_like(x, 0.01)])
    cable = cable_primitives(np.random.default_rng(3), line, 0.01, 1, None, tubes_on)
    for p in cable:
        p.rgba, p.emission, p.specular = np.array([1.0, 0, 0, 1]), 1.0, 0.0
    box = _flat("box", (0.04, 0.1, 0.05), (0.1, 0, 0.05), (0, 0, 1, 1))
    return _layout([table, *cable, box]), cable


def test_tube_mask_matches_rendered_cable_and_capsule_fallback(renderer):
    layout, cable = _red_cable_scene(True)
    assert [p.kind for p in cable] == ["tube"]  # seed 3: a solid-colour cable
    rgb, instances = renderer.render(layout)
    mask = instances > 0
    red = (rgb[..., 0] > 150) & (rgb[..., 1] < 80) & (rgb[..., 2] < 80)
    assert mask.sum() > 150
    assert (red & mask).sum() / mask.sum() > 0.97 and (red & ~mask).sum() <= 2
    blue = (rgb[..., 2] > 150) & (rgb[..., 0] < 80)
    assert blue.sum() > 100 and not (blue & mask).any()
    # no tube slot: the same cable as a capsule chain covers the same pixels
    with MaskRenderer(W, H, MaskRenderSettings(tube_slots=())) as fallback:
        _, capsules = fallback.render(layout)
    chain = capsules > 0
    assert (mask & chain).sum() / (mask | chain).sum() > 0.95
    layout_capsules, cable_capsules = _red_cable_scene(False)
    assert len(cable_capsules) == 39
    _, reference = renderer.render(layout_capsules)
    assert ((reference > 0) & chain).sum() / ((reference > 0) | chain).sum() > 0.99


def test_board_scenes_are_seeded_and_drawn_from_the_datasets_scene_kinds(tmp_path):
    """--scenes board: task-board scenes of the interaction simulator, settled, with every
    background, mount and cable count of the simulated datasets."""
    from cablekit.sim.masks.board import BoardSceneConfig, random_scene_config

    config = MaskDatasetConfig(
        count=2, width=W, height=H, seed=5, scenes="board", board=BoardSceneConfig(settle_time=0.2)
    )
    a = generate_chunk(config, 0)
    b = generate_chunk(config, 0)
    for (_, sa), (_, sb) in zip(a, b, strict=True):
        np.testing.assert_array_equal(sa.rgb, sb.rgb)
        np.testing.assert_array_equal(sa.instances, sb.instances)
        assert sa.rgb.shape == (H, W, 3) and sa.instances.shape == (H, W)
        n = int(sa.instances.max())
        assert 1 <= n <= 6 and 0.001 < sa.mask.mean() < 0.5
        assert set(np.unique(sa.instances)) <= set(range(n + 1))
    rng = np.random.default_rng(0)
    drawn = [random_scene_config(rng, BoardSceneConfig(), W, H) for _ in range(200)]
    assert {d.background for d in drawn} == {"wood", "bushes", "cables", "hoses"}
    assert {d.mount for d in drawn} == {"board", "frame"}
    assert all(d.cable_count >= 4 for d in drawn if d.entangled)
    assert min(d.cable_count for d in drawn) == 1 and max(d.cable_count for d in drawn) == 6
    with pytest.raises(InputError, match="--scenes"):
        MaskDatasetConfig(scenes="photos")
    write_mask_dataset(tmp_path / "board", replace(config, count=1))
    assert read_mask_dataset(tmp_path / "board").scenes == "board"
    assert read_mask_dataset(tmp_path / "board").load(0)[1].any()


def test_shadows_keep_the_drawn_share_of_the_light(renderer):
    """The ambient light casts no shadow: a box's shadow on a white table keeps
    ``ambient / (ambient + diffuse * cos)`` of the lit brightness. Ambient light on the key
    light would leave it black, as MuJoCo's shadow removes all of the shadowing light."""
    from cablekit.sim.masks.layout import ambient_for_shadow, ambient_light

    level, diffuse = 0.4, 1.0
    ambient, scale = ambient_for_shadow(level, diffuse)
    assert ambient == pytest.approx(0.4 * 1.175) and scale == pytest.approx(0.6 * 1.175 / 0.8)
    table = _flat("plane", (2, 2, 0.1), (0, 0, 0), (1, 1, 1, 1))
    table.emission = 0.0
    box = _flat("box", (0.04, 0.04, 0.04), (-0.12, 0, 0.12), (0, 0, 1, 1))
    key = Light(
        np.array([-1.0, 0, 1.0]),
        np.array([1.0, 0, -1.0]),
        np.full(3, diffuse * scale * 0.5),
        np.zeros(3),
        np.zeros(3),
        directional=True,
        shadow=True,
    )
    layout = MaskLayout(_top_down_camera(), [table, box], [], [], shadows=True)
    eye, target = np.array([0.0, 0, 0.5]), np.zeros(3)
    shade, lit = (slice(33, 39), slice(40, 50)), (slice(33, 39), slice(70, 90))

    def ratio(lights) -> float:
        layout.lights = lights
        grey = renderer.render(layout)[0].astype(float).mean(axis=2)
        return float(grey[shade].mean() / grey[lit].mean())

    cosine = np.sqrt(0.5)  # the key light's incidence on the table
    expected = ambient / (ambient + diffuse * scale * 0.5 * cosine)
    assert ratio([ambient_light(np.full(3, ambient), target, eye), key]) == pytest.approx(
        expected, abs=0.01
    )
    key.ambient = np.full(3, ambient)
    assert ratio([key]) < 0.05


def test_rings_are_tight_fat_non_cable_loops_resting_on_the_table():
    from cablekit.sim.masks.scenery import ring

    for seed in range(40):
        rng = np.random.default_rng(seed)
        parts = ring(rng, np.array([0.3, -0.2]), 0.5, np.array([0.9, 0.1, 0.1]))
        assert parts and all(p.kind == "capsule" and p.label == 0 for p in parts)
        tube = parts[0].size[0]
        assert 0.003 <= tube <= 0.12 and all(p.size[0] == tube for p in parts)
        ends = np.array([p.position for p in parts])
        if len(parts) == 39:  # a closed ring of 40 points: every capsule as far from its centre
            distance = np.linalg.norm(ends - ends.mean(axis=0), axis=1)
            assert np.ptp(distance) < 1e-9 * distance.mean() + 1e-12
            assert 1.2 <= distance.mean() / tube <= 4.0
        lowest = min(p.position[2] - abs(p.rotation[2, 2]) * p.size[2] for p in parts) - tube
        assert lowest > -0.1 * tube  # on the table or above it, never sunk into it


def test_clutter_posts_stand_on_the_table_and_rods_lie_on_it():
    from cablekit.sim.masks.layout import LayoutConfig
    from cablekit.sim.masks.scenery import clutter

    config = LayoutConfig(clutter_count=(300, 300))
    parts = clutter(np.random.default_rng(3), config, 2, np.zeros(3), 0.5)
    kinds = {p.kind for p in parts}
    assert {"box", "cylinder", "capsule", "sphere", "ellipsoid"} <= kinds
    posts = [p for p in parts if p.kind == "cylinder" and abs(p.rotation[2, 2]) > 0.999]
    upright = [p for p in posts if p.size[1] == 0.0]  # rods standing as posts
    assert upright
    for p in upright:
        if p.position[2] <= p.size[2] + 1e-9:  # not lifted: its foot is on the table
            assert p.position[2] == pytest.approx(p.size[2])
    lying = [
        p for p in parts if p.kind == "cylinder" and p.size[1] == 0.0 and p.rotation[2, 2] == 0
    ]
    assert lying
    for p in lying:
        if p.position[2] <= p.size[0] + 1e-9:
            assert p.position[2] == pytest.approx(p.size[0])


def test_foreground_objects_are_large_short_and_between_camera_and_table():
    from cablekit.sim.masks.layout import LayoutConfig, random_camera
    from cablekit.sim.masks.scenery import foreground_objects

    rng = np.random.default_rng(11)
    config = LayoutConfig(foreground_count=(2, 2))
    assert foreground_objects(rng, LayoutConfig(foreground_count=(0, 0)), None, None, 1.0) == []
    for _ in range(30):
        camera, target, extent = random_camera(config, rng, 448, 336)
        eye = camera.world_T_camera[:3, 3]
        parts = foreground_objects(rng, config, camera, target, extent)
        assert len(parts) == 2
        for p in parts:
            assert p.label == 0 and p.kind in {"ellipsoid", "sphere", "box", "cylinder", "capsule"}
            assert p.position[2] >= p.size.max() - 1e-12  # above the table
            along = (p.position - eye) @ (target - eye) / np.linalg.norm(target - eye) ** 2
            assert 0.3 < along < 1.0  # in front of the camera, nearer than the table's centre
            if p.kind == "capsule":  # a bottle, not a cable: at most 3 times as long as wide
                assert (p.size[2] + p.size[0]) / p.size[0] <= 3.0 + 1e-9


def test_frames_are_straight_tubes_joined_at_corners_standing_on_the_table():
    from cablekit.sim.masks.scenery import _bent_rail, frame

    for seed in range(40):
        parts = frame(np.random.default_rng(seed), np.array([0.2, 0.1]), 0.5, np.full(3, 0.5))
        tubes = [p for p in parts if p.kind == "capsule"]
        assert len(tubes) >= 3 and all(p.label == 0 for p in parts)
        assert {p.kind for p in parts} <= {"capsule", "sphere"}
        radius = tubes[0].size[0]
        assert 0.003 <= radius <= 0.04 and all(p.size[0] == radius for p in tubes)
        assert all(2 * p.size[2] >= 8 * radius - 1e-12 for p in tubes)  # 4 diameters at least
        lowest = min(p.position[2] - abs(p.rotation[2, 2]) * p.size[2] - radius for p in tubes)
        assert lowest == pytest.approx(0.0, abs=1e-9)  # resting on the table
    for seed in range(20):
        points, edges = _bent_rail(np.random.default_rng(seed), 1.0)
        assert edges[: len(points) - 1] == [(i, i + 1) for i in range(len(points) - 1)]
        steps = np.diff(points, axis=0)
        steps /= np.linalg.norm(steps, axis=1, keepdims=True)
        turns = np.degrees(np.arccos(np.sum(steps[1:] * steps[:-1], axis=1)))
        assert np.all((turns > 40 - 1e-6) & (turns < 130 + 1e-6))  # corners, not bends


def test_cloth_folds_are_low_wide_ridges_on_their_sheet():
    from cablekit.sim.masks.scenery import cloth

    upright = 0
    for seed in range(30):
        sheet, *folds = cloth(np.random.default_rng(seed), np.array([0.0, 0.3]), 0.5, np.ones(3))
        assert sheet.kind == "box" and 2 <= len(folds) <= 7
        normal = sheet.rotation[:, 2]
        upright += abs(normal[2]) < 1e-9
        if abs(normal[2]) > 1 - 1e-9:  # lying flat: the sheet's underside on the table
            assert sheet.position[2] == pytest.approx(sheet.size[2])
        for f in folds:
            assert f.kind == "ellipsoid" and f.label == 0
            np.testing.assert_array_equal(f.rgba, sheet.rgba)
            assert 0.3 - 1e-9 <= f.size[2] / f.size[1] <= 0.8 + 1e-9  # flat, not round
            assert f.size[0] >= f.size[1]  # long
            np.testing.assert_allclose(f.rotation[:, 2], normal, atol=1e-9)
            # centred in the sheet's top face: half sunk into it
            assert (f.position - sheet.position) @ normal == pytest.approx(sheet.size[2])
    assert 3 <= upright <= 20
