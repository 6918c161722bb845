"""`cablekit evaluate` on broken datasets, broken caches and bad output paths (issue 14)."""

from __future__ import annotations

import csv
import json
import os
import shutil

import numpy as np
import pytest
from test_evaluate_command import write_sequence

from cablekit.cli import main
from cablekit.evaluate import EvaluationOptions, run_evaluation
from cablekit.evaluate.jobs import SegmentTask, segment_one, serial_map
from cablekit.io import write_multigrasp

FAST = ["--flow", "oracle", "--quiet", "--panels", "0", "--betas", "0.4", "--methods", "mcor"]


def _dataset(root):
    rng = np.random.default_rng(5)
    for i, split in enumerate(("validation", "validation", "test", "test")):
        write_sequence(root, f"seq{i}", split, rng)
    write_multigrasp(root / "multigrasp_sequences.json", [["seq2", "seq3"]])
    return root


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    return _dataset(tmp_path_factory.mktemp("clean"))


@pytest.fixture
def broken(clean, tmp_path):
    """A fresh copy of the clean dataset to break."""
    return shutil.copytree(clean, tmp_path / "data")


def _err(capsys) -> list[str]:
    err = capsys.readouterr().err.strip().splitlines()
    assert "Traceback" not in "\n".join(err)
    return err


def _evaluate(data, out, capsys, *extra) -> tuple[int, list[str]]:
    status = main(["evaluate", str(data), "--out", str(out), *FAST, *extra])
    return status, _err(capsys)


def _table_iv(out):
    with open(out / "table_iv.csv") as fh:
        return list(csv.DictReader(fh))


ANN = "motion_correlation_annotations"
BUF = "motion_correlation_buffers"


def test_missing_actions_file_names_the_sequence(broken, tmp_path, capsys):
    (broken / BUF / "seq3" / "actions_gripper.json").unlink()
    status, err = _evaluate(broken, tmp_path / "out", capsys)
    assert status == 2 and len(err) == 1
    assert "sequence seq3 (annotated in test) has no actions_gripper.json" in err[0]
    assert not (tmp_path / "out").exists()  # checked before any output is written


def test_annotated_sequence_without_folder(broken, tmp_path, capsys):
    shutil.rmtree(broken / BUF / "seq0")
    status, err = _evaluate(broken, tmp_path / "out", capsys)
    assert status == 2 and len(err) == 1
    assert "sequence seq0 (annotated in validation) has no folder" in err[0]


def test_annotation_of_another_image_is_an_error(broken, tmp_path, capsys):
    folder = broken / ANN / "test" / "seq2"
    (target,) = os.listdir(folder)
    assert target == "cable_mask_00000082.png"  # 2 actions x 41 images + the target
    (folder / target).rename(folder / "cable_mask_00000042.png")
    status, err = _evaluate(broken, tmp_path / "out", capsys)
    assert status == 2 and len(err) == 1
    assert "seq2" in err[0]
    assert "annotation is of image 42, but the target (last) image is 82" in err[0]


def test_sequence_annotated_in_both_splits_is_an_error(broken, tmp_path, capsys):
    shutil.copytree(broken / ANN / "test" / "seq2", broken / ANN / "validation" / "seq2")
    status, err = _evaluate(broken, tmp_path / "out", capsys)
    assert status == 2 and len(err) == 1
    assert "sequence seq2 is annotated in both validation and test" in err[0]


def test_sequence_without_actions_is_named(broken, tmp_path, capsys):
    path = broken / BUF / "seq1" / "actions_gripper.json"
    doc = json.loads(path.read_text())
    doc["action_buffer"] = [-1] * len(doc["action_buffer"])
    path.write_text(json.dumps(doc))
    status, err = _evaluate(broken, tmp_path / "out", capsys)
    assert status == 2 and len(err) == 1
    assert "sequence seq1 (annotated in validation) has no action" in err[0]


def test_hidden_entries_in_a_split_are_not_sequences(broken, tmp_path, capsys):
    (broken / ANN / "test" / ".DS_Store").write_text("x")
    (broken / ANN / "test" / ".cache").mkdir()
    options = EvaluationOptions(flow="oracle", methods=("mcor",), betas=(0.4,), progress=False)
    report = run_evaluation(broken, tmp_path / "out", options)
    assert json.loads((tmp_path / "out" / "results.json").read_text())["test"] == ["seq2", "seq3"]
    assert report.table_iv[0].n_sequences == 2


def test_truncated_cache_entry_is_recomputed_through_the_executor(clean, tmp_path, capsys):
    calls: list[list[str]] = []

    def executor(fn, tasks, progress):
        assert fn is segment_one and all(isinstance(t, SegmentTask) for t in tasks)
        calls.append([t.sequence_dir.name for t in tasks])
        return serial_map(fn, tasks, progress)

    options = EvaluationOptions(flow="oracle", methods=("mcor",), betas=(0.4,), progress=False)
    out = tmp_path / "out"
    run_evaluation(clean, out, options, executor=executor)
    assert calls == [["seq0", "seq1", "seq2", "seq3"]]
    first = _table_iv(out)
    npz = out / "segmentation" / "oracle-gripper-armauto-pc30" / "seq2" / "action_00.npz"
    data = npz.read_bytes()
    npz.write_bytes(data[: len(data) // 2])
    run_evaluation(clean, out, options, executor=executor)
    assert calls[1] == ["seq2"]  # only the broken entry, segmented again
    assert npz.read_bytes() == data and _table_iv(out) == first
    run_evaluation(clean, out, options, executor=executor)
    assert len(calls) == 2  # all current: nothing to run


def test_photometric_max_off_and_values(clean, tmp_path, capsys):
    from cablekit.cli import build_parser
    from cablekit.commands.evaluate import options_from_args

    parser = build_parser()
    base = ["evaluate", str(clean), "--out", str(tmp_path / "o")]
    off = parser.parse_args([*base, "--photometric-max", "off"])
    assert options_from_args(off).photometric_max is None
    on = parser.parse_args([*base, "--photometric-max", "12.5"])
    assert options_from_args(on).photometric_max == 12.5
    for bad in ("-1", "inf", "nan", "a lot"):
        with pytest.raises(SystemExit) as exc:  # argparse's usage error
            parser.parse_args([*base, "--photometric-max", bad])
        assert exc.value.code == 2
    assert "expected a non-negative number or 'off', got 'a lot'" in capsys.readouterr().err


def test_help_uses_the_conventions(capsys):
    with pytest.raises(SystemExit):
        main(["evaluate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "[-h] --out DIR" in text and " DATASET" in text
    assert "--photometric-max V|off" in text
    assert "(default: dis;" in text and "(default: 1)" in text and "(default: off" in text
    assert "(default " not in text.replace("(default: ", "")


def test_out_is_a_file_or_below_a_file(clean, tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("keep")
    status, err = _evaluate(clean, f, capsys)
    assert status == 2 and len(err) == 1 and "exists and is not a folder" in err[0]
    status, err = _evaluate(clean, f / "sub", capsys)
    assert status == 2 and len(err) == 1 and f"--out {f / 'sub'}: lies below a file" in err[0]
    assert f.read_text() == "keep"


def test_out_is_a_foreign_folder(clean, tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "report.md").write_text("my notes")
    status, err = _evaluate(clean, out, capsys)
    assert status == 2 and len(err) == 1
    assert "holds files cablekit did not write, not a cablekit evaluation output" in err[0]
    assert (out / "report.md").read_text() == "my notes" and sorted(os.listdir(out)) == ["report.md"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_out_in_a_read_only_folder(clean, tmp_path, capsys):
    parent = tmp_path / "ro"
    parent.mkdir()
    parent.chmod(0o500)
    try:
        status, err = _evaluate(clean, parent / "out", capsys)
    finally:
        parent.chmod(0o700)
    assert status == 2 and len(err) == 1 and "is not writable" in err[0]


def test_figure_legends_use_method_names():
    from cablekit.evaluate.figures import table_iv_bars

    rows = [
        {"method": m, "beta": 0.4, "combine": "union", "recall": 0.5, "precision": 0.5,
         "f_beta": 0.5, "iou": 0.3}
        for m in ("mseg", "flowstd", "mcor")
    ]  # fmt: skip
    fig = table_iv_bars(rows, 0.4, "t")
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert texts == ["MSeg", "No gripper ablation", "MCor"]


def test_claim_output_folder_maps_os_errors(tmp_path, monkeypatch):
    """A folder that cannot be made (simulated: root may write anywhere) or a loop: one-line InputError."""
    import json
    from pathlib import Path

    from cablekit.errors import InputError
    from cablekit.io.outputs import OWNER_FILE, claim_output_folder

    def refuse(self, *args, **kwargs):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "mkdir", refuse)
    with pytest.raises(InputError, match=r"^--out .*/new: cannot write there \(Permission denied\)$"):
        claim_output_folder(tmp_path / "new", "evaluation")
    monkeypatch.undo()
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    with pytest.raises(InputError, match=r"^--out .*loop/out: goes through a symbolic-link loop$"):
        claim_output_folder(loop / "out", "evaluation")
    assert claim_output_folder(tmp_path / "ok", "evaluation").is_dir()
    owner = json.loads((tmp_path / "ok" / OWNER_FILE).read_text())
    assert (owner["kind"], owner["files"]) == ("evaluation", [])
    (tmp_path / "ok" / "cache.npz").write_bytes(b"x")
    assert claim_output_folder(tmp_path / "ok", "evaluation") == tmp_path / "ok"
    with pytest.raises(InputError, match=r"holds a cablekit evaluation, not a cablekit exploration"):
        claim_output_folder(tmp_path / "ok", "exploration")
    (tmp_path / "user").mkdir()
    (tmp_path / "user" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match=r"holds files cablekit did not write"):
        claim_output_folder(tmp_path / "user", "evaluation")
    assert (tmp_path / "user" / "notes.txt").read_text() == "mine"
