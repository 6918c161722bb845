"""Simulated datasets: the scenario mix, the split layout, resuming, and the command."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from robustness_cases import abandoned_temporary

from cablekit.cli import main
from cablekit.io import CMCorDataset, read_sequence
from cablekit.sim.dataset import (
    DatasetConfig,
    configuration_scenes,
    dataset_jobs,
    multigrasp_groups,
    pending_jobs,
)


def test_scenario_mix_like_table_i():
    config = DatasetConfig(seed=3)
    scenes = configuration_scenes(config)
    assert len(scenes) == 8
    assert sorted({s.background for s, _ in scenes}) == ["bushes", "cables", "hoses", "wood"]
    assert sum(s.mount == "frame" for s, _ in scenes) == 2
    assert sum(s.entangled for s, _ in scenes) == 2
    assert all(2 <= s.cable_count <= 6 for s, _ in scenes)
    jobs = dataset_jobs(config)
    assert [j.split for j in jobs].count("validation") == 8
    assert [j.split for j in jobs].count("test") == 66
    assert {j.configuration for j in jobs if j.split == "validation"} == set(range(8))
    assert len({j.name for j in jobs}) == 74
    # same seed, same dataset; another seed, another one
    assert dataset_jobs(DatasetConfig(seed=3)) == jobs
    assert dataset_jobs(DatasetConfig(seed=4)) != jobs
    groups = multigrasp_groups(jobs)
    assert groups and all(len(g) >= 2 for g in groups)
    assert sum(len(g) for g in groups) <= 74


def test_dataset_command_writes_split_layout_and_resumes(tmp_path, capsys):
    out = tmp_path / "sim"
    args = [
        "simulate", "dataset", "--out", str(out), "--validation", "1", "--test", "1",
        "--seed", "2", "--width", "160", "--height", "120", "--frames-per-period", "4",
        "--flow-every", "0", "--jobs", "2",
    ]  # fmt: skip
    assert main(args) == 0
    dataset = CMCorDataset(out)
    names = dataset.sequence_names()
    assert len(names) == 2
    assert dataset.split_names("validation") == [names[0]]
    assert dataset.split_names("test") == [names[1]]
    for name in names:
        seq = read_sequence(dataset.sequence_dir(name))
        ann = dataset.annotation(name)
        assert ann.index == seq.target_index
        assert seq.metadata.image_size == (160, 120)
        assert not any((dataset.sequence_dir(name) / "ground_truth").glob("flow_*"))
    assert json.loads((out / "multigrasp_sequences.json").read_text()) == []
    first = read_sequence(dataset.sequence_dir(names[0]))[5].rgb

    # an interrupted sequence leaves only a hidden temporary folder: it is redone
    jobs = dataset_jobs(DatasetConfig(validation=1, test=1, seed=2))
    stale = abandoned_temporary(out / "motion_correlation_buffers" / jobs[1].name)
    assert len(pending_jobs(out, jobs)) == 0 and not stale.exists()
    capsys.readouterr()
    assert main(args) == 0
    assert "2 of 2 sequences already complete" in capsys.readouterr().err
    # a removed sequence is simulated again, identically (same seed, fresh process)
    shutil.rmtree(dataset.sequence_dir(names[0]))
    assert main(args) == 0
    assert "1 of 2 sequences already complete" in capsys.readouterr().err
    assert np.array_equal(read_sequence(dataset.sequence_dir(names[0]))[5].rgb, first)

    # other settings on the same dataset are refused with one line, before simulating anything
    before = sorted(p.name for p in (out / "motion_correlation_buffers").iterdir())
    capsys.readouterr()
    other = [a if a != "120" else "90" for a in args]
    assert main(other) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "simulated with other settings" in err[0]
    assert "scene.height 120 -> 90" in err[0] and str(out) in err[0]
    assert main([*args[:-2], "--jobs", "1", "--seed", "3"]) == 2
    assert "seed 2 -> 3" in capsys.readouterr().err
    assert sorted(p.name for p in (out / "motion_correlation_buffers").iterdir()) == before
    # a dataset without the settings file (older cablekit, or not ours) is not added to
    (out / "simulation.json").unlink()
    assert main(args) == 2
    assert "no simulation.json" in capsys.readouterr().err


def test_sequence_and_preview_commands(tmp_path):
    seq_dir = tmp_path / "one"
    common = ["--width", "160", "--height", "120", "--frames-per-period", "4", "--cables", "2"]
    assert main(["simulate", "sequence", "--out", str(seq_dir), "--flow-every", "10", *common]) == 0
    seq = read_sequence(seq_dir)
    flows = sorted(p.name for p in (seq_dir / "ground_truth").glob("flow_*"))
    assert flows[0] == "flow_00000000.npz" and flows[-1] == f"flow_{seq.target_index:08d}.npz"
    assert len(flows) == len(range(0, seq.target_index, 10)) + 1
    png = tmp_path / "preview.png"
    assert main(["simulate", "preview", "--sequence", str(seq_dir), "--out", str(png)]) == 0
    from cablekit.io import read_image_rgb

    image = read_image_rgb(png)
    assert image.shape == (120, 320, 3)
    assert main(["simulate", "sequence", "--out", str(seq_dir), "--cables", "7"]) == 2


def test_a_hidden_tmp_folder_is_left_alone_where_cablekit_started_no_dataset(tmp_path):
    """Without cablekit's settings file the folder is not a dataset cablekit began, so a
    ``.<sequence>.*.tmp`` there is not one of its left-overs: it is kept, contents and all."""
    jobs = dataset_jobs(DatasetConfig(validation=1, test=1, seed=2))
    theirs = tmp_path / "motion_correlation_buffers" / f".{jobs[0].name}.mine.tmp"
    theirs.mkdir(parents=True)
    (theirs / "notes.txt").write_text("keep")
    assert len(pending_jobs(tmp_path, jobs)) == 2
    assert (theirs / "notes.txt").read_text() == "keep"


def test_an_unplaceable_scene_seed_is_redrawn(monkeypatch):
    """Dataset seed 9191 first draws a scene seed whose six entangled cables cannot be placed without
    overlap; the configuration gets the next draw instead, and the other datasets' seeds stay."""
    from cablekit.sim import dataset as ds
    from cablekit.sim.scene_layout import PlacementError, cables_placeable

    config = ds.DatasetConfig(validation=8, test=20, seed=9191)
    scenes = ds.configuration_scenes(config)
    assert scenes[1][0].cable_count == 6 and not cables_placeable(scenes[1][0], 1456219154)
    assert [seed for _, seed in scenes[:2]] == [219741819, 1121373261]
    assert all(cables_placeable(scene, seed) for scene, seed in scenes)
    monkeypatch.setattr(ds, "cables_placeable", lambda scene, seed: False)
    with pytest.raises(PlacementError, match="20 scene draws"):
        ds.configuration_scenes(config)
