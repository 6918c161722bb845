"""`cablekit evaluate --online`: every method also evaluated in the online order.

Two tiny synthetic datasets (tests/test_evaluate_command.py's scene: a grasped band
that follows the gripper, a neighbour band that jiggles): in ``coincide`` the
neighbour is at rest in each action's first image, so every action's reference
image R is the target image T pixel for pixel and the online results equal the
offline ones (tests/test_online.py); in ``moved`` (the original scene) it is not.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from test_evaluate_command import H, W
from test_evaluate_command import write_sequence as write_moved_sequence

from cablekit.cli import main
from cablekit.evaluate import EvaluationOptions, run_evaluation
from cablekit.evaluate.cache import cache_dir, cache_is_current, options_cache_dir
from cablekit.evaluate.jobs import serial_map
from cablekit.evaluate.metrics import SegmentationMetrics
from cablekit.evaluate.protocol import TableIVRow, latency_after_target, table_iii
from cablekit.evaluate.report import table_iv_csv_rows, table_iv_markdown

FAST = ["--flow", "dis", "--quiet", "--panels", "0", "--betas", "0.4", "--prior", "none"]
#: table_iv.csv's columns without --online (as before the online order existed).
OFFLINE_COLUMNS = (
    "flow,method,label,combine,beta,recall,precision,f_beta,iou,n_sequences,"
    "n_empty_predictions,paper_recall,paper_precision,paper_f_beta,paper_iou"
)


def write_coinciding_sequence(root, name, split, rng):
    """The scene of ``test_evaluate_command.write_sequence`` with the neighbour band at rest
    in each action's first image: every action's first image equals the target."""
    write_moved_sequence(root, name, split, rng, neighbour_rests_first=True)


def _dataset(root, writer):
    rng = np.random.default_rng(5)
    for i, split in enumerate(("validation", "validation", "test", "test")):
        writer(root, f"seq{i}", split, rng)
    return root


@pytest.fixture(scope="module")
def coincide(tmp_path_factory):
    return _dataset(tmp_path_factory.mktemp("coincide"), write_coinciding_sequence)


@pytest.fixture(scope="module")
def moved(tmp_path_factory):
    return _dataset(tmp_path_factory.mktemp("moved"), write_moved_sequence)


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _by_order(out):
    """table_iv.csv as {order: {(method, beta, combine): row without order and paper}}."""
    table: dict = {}
    for r in _rows(out / "table_iv.csv"):
        key = (r["method"], float(r["beta"]), r["combine"])
        table.setdefault(r["order"], {})[key] = {
            k: v for k, v in r.items() if k != "order" and not k.startswith("paper")
        }
    return table


def test_online_rows_equal_offline_where_reference_and_target_coincide(coincide, tmp_path):
    out = tmp_path / "ev"
    assert main(["evaluate", str(coincide), "--out", str(out), *FAST, "--online"]) == 0
    table = _by_order(out)
    assert table["online"] == table["offline"]  # every method, union and intersection
    assert len(table["offline"]) == 6
    mcor = table["offline"][("mcor", 0.4, "union")]  # measured: R 0.984, P 0.995, F 0.994
    assert float(mcor["precision"]) > 0.95 and float(mcor["recall"]) > 0.95
    assert float(table["offline"][("mseg", 0.4, "union")]["precision"]) < 0.6  # 0.48
    t3 = _rows(out / "table_iii.csv")
    assert [r["order"] for r in t3] == ["offline", "online"]
    assert {k: v for k, v in t3[0].items() if not k.startswith(("order", "paper"))} == {
        k: v for k, v in t3[1].items() if not k.startswith(("order", "paper"))
    }
    assert t3[0]["paper_c0_min"] == "0.18" and t3[1]["paper_c0_min"] == ""
    per_seq = _rows(out / "per_sequence.csv")
    assert {r["order"] for r in per_seq} == {"offline", "online"} and len(per_seq) == 2 * 2 * 6
    # the cache holds both orders, each online entry with its OnlineTimings
    for name in ("seq0", "seq3"):
        entry = cache_dir(out, "dis", "gripper", name, "auto", 30.0, online=True)
        online = json.loads((entry / "result.json").read_text())["extra"]["online"]
        assert online["enabled"] is True and online["target_flows"] == 2
        assert online["outside_pixels"] == {"0": 0, "1": 0}  # T -> R is no motion
    results = json.loads((out / "results.json").read_text())
    assert results["orders"] == ["offline", "online"]
    assert [r["order"] for r in results["table_iv"][:2]] == ["offline", "online"]
    assert results["table_iv"][1]["paper"] is None
    latency = {
        (r["order"], r["step"]): r for r in results["table_vi_online"]["latency_after_target"]
    }
    offline = latency[("offline", "result after the target image (every flow follows it)")]
    online = latency[("online", "result after the target image")]
    assert offline["sequences"] == online["sequences"] == 4
    assert 0 < online["mean_seconds"] < offline["mean_seconds"]
    assert len(results["table_vi_online"]["stages"]) == 4
    report = (out / "report.md").read_text()
    assert "| MCor (online) ∪ | 0.4 |" in report and "- orders: offline and online" in report
    assert "After the target image:" in report


def test_adding_online_reuses_the_offline_cache_and_leaves_offline_outputs(moved, tmp_path):
    out = tmp_path / "ev"
    tasks: list = []

    def executor(fn, todo, progress=None):
        tasks.extend(todo)
        return serial_map(fn, todo, progress)

    def run(online):
        options = EvaluationOptions(
            betas=(0.4,), prior="none", panels=0, progress=False, online=online
        )
        return run_evaluation(moved, out, options, executor)

    run(False)
    assert [t.online for t in tasks] == [False] * 4
    offline_csv = (out / "table_iv.csv").read_bytes()
    assert offline_csv.decode().splitlines()[0] == OFFLINE_COLUMNS
    results = json.loads((out / "results.json").read_text())
    assert "orders" not in results and "table_vi_online" not in results
    assert "- orders:" not in (out / "report.md").read_text()
    cached = out / "segmentation" / "dis-gripper-armauto-pc30"
    stamps = sorted(p.stat().st_mtime_ns for p in cached.rglob("result.json"))

    tasks.clear()
    report = run(True)
    assert [t.online for t in tasks] == [True] * 4  # only the online order was segmented
    assert sorted(p.stat().st_mtime_ns for p in cached.rglob("result.json")) == stamps
    assert len(list((out / "segmentation" / "dis-gripper-armauto-pc30-online").iterdir())) == 4
    table = _by_order(out)
    plain = {
        (r["method"], float(r["beta"]), r["combine"]): {
            k: v for k, v in r.items() if not k.startswith("paper")
        }
        for r in csv.DictReader(offline_csv.decode().splitlines())
    }
    assert table["offline"] == plain  # the offline rows are the offline run's
    assert table["online"].keys() == plain.keys()
    # measured: MCor union offline R 0.996 P 0.979 F 0.982, online R 0.997 P 0.975 F 0.978;
    # MSeg takes the jiggled neighbour in both orders (precision 0.36 / 0.44)
    f = {o: float(table[o][("mcor", 0.4, "union")]["f_beta"]) for o in ("offline", "online")}
    assert f["offline"] == pytest.approx(0.982, abs=0.02) and abs(f["online"] - f["offline"]) < 0.02
    for order in ("offline", "online"):
        mcor = table[order][("mcor", 0.4, "union")]
        assert float(mcor["precision"]) > 0.95 and float(mcor["recall"]) > 0.95
        assert float(table[order][("mseg", 0.4, "union")]["precision"]) < 0.6
    assert [r.order for r in report.table_iv[:2]] == ["offline", "online"]
    assert report.latency and report.latency[-1].step == "result after the target image"

    tasks.clear()
    run(False)  # dropping --online again: nothing segmented, the same table_iv.csv
    assert tasks == [] and (out / "table_iv.csv").read_bytes() == offline_csv


def test_each_target_prior_is_computed_once_for_both_orders(coincide, tmp_path, monkeypatch):
    import cablekit.detect.prior as prior_module

    folder = tmp_path / "priors"
    folder.mkdir()
    for i in range(4):
        p = np.full((H, W), 0.1, np.float32)
        p[18:30] = 0.9
        np.save(folder / f"seq{i}.npy", p)
    calls: list[str] = []
    real = prior_module.cable_prior

    def counted(source, rgb, sequence_dir=None, sequence=""):
        calls.append(sequence)
        return real(source, rgb, sequence_dir, sequence)

    monkeypatch.setattr(prior_module, "cable_prior", counted)
    out = tmp_path / "ev"
    args = ["evaluate", str(coincide), "--out", str(out), *FAST, "--methods", "mcor"]
    assert main([*args, "--prior", str(folder), "--online"]) == 0
    assert sorted(calls) == ["seq0", "seq1", "seq2", "seq3"]
    table = _by_order(out)
    assert (
        table["online"][("mcor_prior", 0.4, "union")]
        == table["offline"][("mcor_prior", 0.4, "union")]
    )
    steps = [
        r["step"]
        for r in json.loads((out / "results.json").read_text())["table_vi_online"][
            "latency_after_target"
        ]
    ]
    assert steps[-1] == "cable prior of the target image"


def test_online_with_the_oracle_flow_is_a_one_line_error(coincide, tmp_path, capsys):
    args = ["evaluate", str(coincide), "--out", str(tmp_path / "o"), "--flow", "oracle"]
    assert main([*args, "--online", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--online: the oracle flow holds flows from the target" in err[0]
    assert not (tmp_path / "o").exists()


def test_the_order_keys_the_cache(tmp_path):
    options = EvaluationOptions(prior="none")
    offline = options_cache_dir(tmp_path, options, "s")
    online = options_cache_dir(tmp_path, options, "s", online=True)
    assert offline.parent.name == "dis-gripper-armauto-pc30"
    assert online.parent.name == "dis-gripper-armauto-pc30-online"
    assert cache_dir(tmp_path, "dis", "pixel", "s", "on", None, 1.5, True).parent.name == (
        "dis-pixel-arm-fb1.5-online"
    )
    assert not cache_is_current(online, options, online=True)  # nothing there yet


def test_table_rows_of_both_orders():
    m = SegmentationMetrics(recall=0.5, precision=0.8, f_beta=0.7, iou=0.45, beta=0.4)
    rows = [
        TableIVRow("mcor", 0.4, "union", m, 3, 0),
        TableIVRow("mcor", 0.4, "union", m, 3, 1, "online"),
    ]
    assert [r.label for r in rows] == ["MCor ∪", "MCor (online) ∪"]
    assert rows[0].paper == (0.4941, 0.7743, 0.6888, 0.4292) and rows[1].paper is None
    md = table_iv_markdown(rows).splitlines()
    assert md[2].endswith("| 0/3 | 0.494 / 0.774 / 0.689 / 0.429 |")
    assert md[3].startswith(
        "| MCor (online) ∪ | 0.4 | 0.5000 | 0.8000 | 0.7000 | 0.4500 | 1/3 | – |"
    )
    csv_rows = table_iv_csv_rows(rows, "dis", order=True)
    assert list(csv_rows[0])[:3] == ["flow", "method", "order"]
    assert [r["order"] for r in csv_rows] == ["offline", "online"]
    assert "order" not in table_iv_csv_rows(rows, "dis")[0]
    assert rows[1].as_dict(order=True)["order"] == "online" and "order" not in rows[0].as_dict()
    assert table_iii({}, "online") == []
    latency = latency_after_target(
        [{"latency_s": 4.0}, {"latency_s": 6.0}],
        [{"latency_s": 0.2}, {"latency_s": 0.4}],
        [{"target_flow_s": 0.1, "mapping_s": 0.02}, {"target_flow_s": 0.3, "mapping_s": 0.04}],
        [0.5, 0.3],
    )
    assert [(r.order, round(r.mean_seconds, 6), r.max_seconds) for r in latency] == [
        ("offline", 5.0, 6.0),
        ("online", 0.2, 0.3),
        ("online", 0.03, 0.04),
        ("online", 0.3, 0.4),
        ("both", 0.4, 0.5),
    ]
