"""Training the cable mask: a tiny run (skipped without PyTorch) and the missing-torch error."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest

from cablekit.errors import MissingDependencyError


def test_missing_torch_names_the_extra(monkeypatch):
    from cablekit.train import require_torch

    monkeypatch.setitem(sys.modules, "torch", None)
    with pytest.raises(MissingDependencyError, match=r"cablekit\[train\]"):
        require_torch()


@pytest.mark.parametrize("precision", ["float32", "bfloat16"])
def test_tiny_training_run_is_reproducible_and_exports(tmp_path, monkeypatch, precision):
    pytest.importorskip("torch", reason="training needs PyTorch (pip install 'cablekit[train]')")
    from cablekit.detect.learned import CableMaskModel
    from cablekit.io.jsonio import read_json
    from cablekit.sim.masks import MaskDatasetConfig, read_mask_dataset, write_mask_dataset
    from cablekit.train.data import AugmentConfig
    from cablekit.train.mask import TrainConfig, train_mask_model

    data = tmp_path / "data"
    write_mask_dataset(data, MaskDatasetConfig(count=4, width=64, height=64, seed=11))
    # no step count given: the precision's default (here 3), recorded in the config
    monkeypatch.setattr("cablekit.train.mask.default_steps", lambda p: {precision: 3}[p])
    config = TrainConfig(
        batch=2,
        eval_every=3,
        holdout=0.25,
        widths=(4, 4, 8, 8, 8),
        augment=AugmentConfig(crop=32),
        precision=precision,
    )
    records = []
    for run in ("a", "b"):
        out = tmp_path / run / "m.onnx"
        records.append(train_mask_model([read_mask_dataset(data)], out, config))
        assert out.is_file() and (tmp_path / run / "m.onnx.sha256").is_file()
        saved = read_json(tmp_path / run / "m.json")
        assert saved["steps_done"] == 3 and saved["config"]["steps"] == 3
        assert saved["holdout_images"] == 1
        assert saved["data"][0]["seed"] == 11 and saved["config"]["precision"] == precision
        prob = CableMaskModel(out).probability(np.zeros((40, 50, 3), np.uint8))
        assert prob.shape == (40, 50)
    # seeded: the same loss and held-out IoU both times
    assert records[0]["history"][-1]["loss"] == pytest.approx(records[1]["history"][-1]["loss"])
    assert records[0]["holdout"]["pooled_iou"] == pytest.approx(records[1]["holdout"]["pooled_iou"])


def test_auto_precision_follows_the_cpu(monkeypatch):
    """auto: bfloat16 only where oneDNN reports native bfloat16 (9x slower without it)."""
    torch = pytest.importorskip("torch", reason="training needs PyTorch")
    from cablekit.train.mask import resolve_precision

    assert resolve_precision(torch, "float32") == "float32"
    assert resolve_precision(torch, "bfloat16") == "bfloat16"
    monkeypatch.setattr(torch.ops.mkldnn, "_is_mkldnn_bf16_supported", lambda: False)
    assert resolve_precision(torch, "auto") == "float32"
    monkeypatch.setattr(torch.ops.mkldnn, "_is_mkldnn_bf16_supported", lambda: True)
    assert resolve_precision(torch, "auto") == "bfloat16"


def test_one_batch_overfits():
    """The loss, the labels of the crops and the network fit together: one batch is learned."""
    torch = pytest.importorskip("torch", reason="training needs PyTorch")
    from cablekit.train.data import AugmentConfig, ImageSet, sample_batch
    from cablekit.train.mask import bce_dice_loss
    from cablekit.train.network import CableNet, NetConfig

    rng = np.random.default_rng(3)
    images = (rng.random((2, 64, 64, 3)) * 150).astype(np.uint8)
    masks = np.zeros((2, 64, 64), bool)
    masks[0, 20:26, :] = True  # a horizontal band and a vertical one
    masks[1, :, 40:44] = True
    images[masks] = (250, 20, 20)
    plain = AugmentConfig(
        crop=64,
        scale=(1, 1),
        brightness=0,
        contrast=0,
        saturation=0,
        channel_shuffle_probability=0,
        grey_probability=0,
    )
    x, y = sample_batch([ImageSet(images, masks)], 4, rng, plain)
    # turned and flipped crops keep each image's mask on its red pixels
    red = (x[:, 0] > 0.8) & (x[:, 1] < 0.3)
    assert np.array_equal(red, y[:, 0] > 0.5) and y.sum() > 0
    torch.manual_seed(0)
    torch.set_num_threads(1)
    net = CableNet(NetConfig((8, 8, 16, 16, 16)))
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    xt, yt = torch.from_numpy(x), torch.from_numpy(y)
    for _ in range(60):
        loss = bce_dice_loss(torch, net.logits(xt), yt, 1.0)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert float(loss.detach()) < 0.15
    net.eval()
    with torch.no_grad():
        pred = net(xt).numpy() > 0.5
    inter = np.logical_and(pred, y > 0.5).sum()
    assert inter / np.logical_or(pred, y > 0.5).sum() > 0.9


def test_onnx_weights_load_back_into_cablenet(tmp_path):
    """--init: the shipped ONNX model, loaded into CableNet, computes what onnxruntime computes."""
    torch = pytest.importorskip("torch", reason="training needs PyTorch")
    import onnxruntime as ort

    from cablekit.detect.learned.model import MODEL_FILE
    from cablekit.errors import FormatError
    from cablekit.io.jsonio import read_json
    from cablekit.train.network import CableNet, NetConfig
    from cablekit.train.resume import load_onnx_weights, set_train_mode

    shipped = read_json(MODEL_FILE.with_suffix(".json"))["config"]
    net = CableNet(NetConfig(tuple(shipped["widths"]), tuple(shipped.get("extra_blocks", [0] * 4))))
    load_onnx_weights(torch, net, MODEL_FILE)
    set_train_mode(torch, net, freeze_batchnorm=True)  # frozen norms: train mode = eval function
    x = np.random.default_rng(5).random((1, 3, 64, 96)).astype(np.float32)
    session = ort.InferenceSession(str(MODEL_FILE), providers=["CPUExecutionProvider"])
    expected = session.run(None, {"rgb": x})[0]
    with torch.no_grad():
        got = net(torch.from_numpy(x)).numpy()
    np.testing.assert_allclose(got, expected, atol=1e-4)
    with pytest.raises(FormatError, match="convolution"):
        load_onnx_weights(torch, CableNet(NetConfig((4, 4, 8, 8, 8))), MODEL_FILE)
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not onnx")
    with pytest.raises(FormatError, match=r"bad\.onnx"):
        load_onnx_weights(torch, net, bad)


def test_boundary_weight_counts_the_band_around_the_mask_edges():
    """--boundary-weight: BCE pixels within 1 px of a boundary weigh 1 + w, the rest 1."""
    torch = pytest.importorskip("torch", reason="training needs PyTorch")
    from cablekit.train.mask import bce_dice_loss, boundary_band

    target = torch.zeros(1, 1, 5, 8)
    target[0, 0, :, 3:5] = 1.0  # a 2 px wide vertical band
    band = boundary_band(torch, target)[0, 0]
    assert band[0].tolist() == [0, 0, 1, 1, 1, 1, 0, 0]
    logits = torch.zeros(1, 1, 5, 8)  # BCE of every pixel is log 2
    plain = float(bce_dice_loss(torch, logits, target, 0.0))
    weighted = float(bce_dice_loss(torch, logits, target, 0.0, 2.0))
    assert plain == pytest.approx(np.log(2))
    assert weighted == pytest.approx(np.log(2) * (1 + 2 * 4 / 8))


def test_evaluations_do_not_change_the_weights(tmp_path):
    """How often the held-out set is evaluated (and the model exported) leaves the trained
    weights as they are: the same seed gives the same model with --eval-every 1 or 4."""
    pytest.importorskip("torch", reason="training needs PyTorch (pip install 'cablekit[train]')")
    from cablekit.detect.learned import CableMaskModel
    from cablekit.sim.masks import MaskDatasetConfig, read_mask_dataset, write_mask_dataset
    from cablekit.train.data import AugmentConfig
    from cablekit.train.mask import TrainConfig, train_mask_model

    data = tmp_path / "data"
    write_mask_dataset(data, MaskDatasetConfig(count=4, width=64, height=64, seed=12))
    rgb = (np.random.default_rng(0).random((48, 64, 3)) * 255).astype(np.uint8)
    probs = []
    for every in (1, 4):
        config = TrainConfig(
            steps=4,
            batch=2,
            eval_every=every,
            holdout=0.25,
            widths=(4, 4, 8, 8, 8),
            augment=AugmentConfig(crop=32),
        )
        out = tmp_path / f"every{every}" / "m.onnx"
        record = train_mask_model([read_mask_dataset(data)], out, config)
        assert len(record["history"]) == 4 // every
        probs.append(CableMaskModel(out).probability(rgb))
    np.testing.assert_array_equal(probs[0], probs[1])


def test_extra_blocks_deepen_the_encoder_stages():
    """--extra-blocks adds 3x3 blocks at 1/4 ... 1/32 only; the output keeps the input's size."""
    torch = pytest.importorskip("torch", reason="training needs PyTorch")
    from cablekit.train.network import CableNet, NetConfig
    from cablekit.train.resume import convolutions_in_call_order

    widths = (4, 4, 8, 8, 8)
    plain = CableNet(NetConfig(widths))
    deep = CableNet(NetConfig(widths, extra_blocks=(1, 0, 2, 3)))
    # stem, 4 x 2 encoder convs, context, 4 laterals, 4 fuses, head
    assert len(convolutions_in_call_order(torch, plain)) == 19
    assert len(convolutions_in_call_order(torch, deep)) == 19 + 6
    assert [len(stage) for stage in deep.down] == [3, 2, 4, 5]
    with torch.no_grad():
        out = deep.eval()(torch.zeros(1, 3, 64, 96))
    assert tuple(out.shape) == (1, 1, 64, 96)


def test_train_mask_rejects_bad_block_counts(capsys):
    from cablekit.cli import main

    with pytest.raises(SystemExit) as stop:
        main(["train", "mask", "--data", "x", "--out", "m.onnx", "--extra-blocks", "1,2"])
    assert stop.value.code == 2
    assert "--extra-blocks: expected 4 non-negative integers, got '1,2'" in capsys.readouterr().err


@pytest.mark.parametrize("bad", ["1.5", "-0.1", "nan", "half"])
def test_train_mask_rejects_a_bad_cable_centred_share(capsys, bad):
    from cablekit.cli import main

    with pytest.raises(SystemExit) as stop:
        main(["train", "mask", "--data", "x", "--out", "m.onnx", "--cable-centred", bad])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert f"--cable-centred: expected a share in [0, 1], got '{bad}'" in err


def test_cable_centred_share_and_precision_reach_the_training_config(monkeypatch, tmp_path):
    """The parsed share is the AugmentConfig's and the precision the TrainConfig's (checked
    up to the point training would start)."""
    from cablekit.cli import main

    seen = {}

    def fake_train(datasets, out, config, *args, **kwargs):
        seen["share"] = config.augment.cable_centred_probability
        seen["precision"] = config.precision
        raise SystemExit(0)

    _stub_training(monkeypatch, fake_train)
    with pytest.raises(SystemExit):
        main(["train", "mask", "--data", "d", "--out", str(tmp_path / "m.onnx"),
              "--cable-centred", "0.25", "--precision", "bfloat16"])  # fmt: skip
    assert seen == {"share": 0.25, "precision": "bfloat16"}


def test_default_steps_follow_the_precision(monkeypatch, tmp_path):
    """Without --steps the config leaves the count to the precision (40000 in bfloat16, 36000
    in float32: each within the hour on two cores); --steps N and TrainConfig checks stand."""
    from cablekit.cli import main
    from cablekit.errors import InputError
    from cablekit.train.mask import TrainConfig, default_steps

    assert (default_steps("bfloat16"), default_steps("float32")) == (40000, 36000)
    seen = []

    def fake_train(datasets, out, config, *args, **kwargs):
        seen.append(config.steps)
        raise SystemExit(0)

    _stub_training(monkeypatch, fake_train)
    for extra in ([], ["--steps", "1234"]):
        with pytest.raises(SystemExit):
            main(["train", "mask", "--data", "d", "--out", str(tmp_path / "m.onnx"), *extra])
    assert seen == [None, 1234]
    with pytest.raises(InputError, match="--steps: expected >= 1, got 0"):
        TrainConfig(steps=0)


def test_train_mask_rejects_an_unknown_precision(capsys):
    from cablekit.cli import main
    from cablekit.errors import InputError
    from cablekit.train.mask import TrainConfig

    with pytest.raises(SystemExit) as stop:
        main(["train", "mask", "--data", "x", "--out", "m.onnx", "--precision", "half"])
    assert stop.value.code == 2
    assert "--precision: invalid choice: 'half'" in capsys.readouterr().err
    with pytest.raises(InputError, match="--precision: expected one of auto, float32, bfloat16"):
        TrainConfig(precision="float16")


class _Dataset:
    count = 1


def _stub_training(monkeypatch, fake_train) -> None:
    """``cablekit train mask`` with no torch needed, any --data, and ``fake_train`` in place
    of :func:`train_mask_model`."""
    monkeypatch.setattr("cablekit.train.require_torch", lambda: None)
    monkeypatch.setattr("cablekit.train.mask.train_mask_model", fake_train)
    monkeypatch.setattr("cablekit.sim.masks.read_mask_dataset", lambda path: _Dataset())


def _run_train_to(monkeypatch, out):
    """``cablekit train mask --out OUT`` up to the point training would start; returns its
    exit status (0: it would have trained)."""
    from cablekit.cli import main

    def fake_train(*args, **kwargs):
        raise SystemExit(0)

    _stub_training(monkeypatch, fake_train)
    try:
        return main(["train", "mask", "--data", "d", "--out", str(out)])
    except SystemExit as stop:
        return stop.code


def test_train_mask_never_overwrites_a_model_it_did_not_train(monkeypatch, tmp_path, capsys):
    import shutil

    from cablekit.detect.learned.model import MODEL_FILE

    foreign = tmp_path / "theirs.onnx"
    foreign.write_bytes(b"someone's model")
    assert _run_train_to(monkeypatch, foreign) == 2
    err = capsys.readouterr().err
    assert f"--out {foreign}: {foreign} exists and is not a model cablekit trained" in err
    assert foreign.read_bytes() == b"someone's model"
    # a record of someone else's beside a missing model is refused too
    (tmp_path / "notes.json").write_text('{"mine": 1}')
    assert _run_train_to(monkeypatch, tmp_path / "notes.onnx") == 2
    assert (tmp_path / "notes.json").read_text() == '{"mine": 1}'
    # a model cablekit trained (its record names its sha256) may be replaced, as may a new name
    for suffix in (".onnx", ".onnx.sha256", ".json"):
        shutil.copy(MODEL_FILE.with_name("cable_mask" + suffix), tmp_path / ("ours" + suffix))
    assert _run_train_to(monkeypatch, tmp_path / "ours.onnx") == 0
    assert _run_train_to(monkeypatch, tmp_path / "new.onnx") == 0
    # the same model with its bytes changed is no longer cablekit's
    (tmp_path / "ours.onnx").write_bytes(b"edited")
    assert _run_train_to(monkeypatch, tmp_path / "ours.onnx") == 2


def _jitter_step_by_step(x, rng, config):
    """The colour jitter's definition, one step after the other."""
    grey = x.mean(axis=2, keepdims=True)
    x = grey + (x - grey) * (1 + rng.uniform(-config.saturation, config.saturation))
    mean = x.mean()
    x = mean + (x - mean) * (1 + rng.uniform(-config.contrast, config.contrast))
    x = x * (1 + rng.uniform(-config.brightness, config.brightness))
    if rng.random() < config.channel_shuffle_probability:
        x = x[..., rng.permutation(3)]
    if rng.random() < config.grey_probability:
        x = np.repeat(x.mean(axis=2, keepdims=True), 3, axis=2)
    return np.clip(x, 0.0, 1.0)


def test_colour_jitter_as_one_matrix_is_the_step_by_step_jitter():
    from cablekit.train.data import AugmentConfig, colour_jitter

    config = AugmentConfig(channel_shuffle_probability=0.5, grey_probability=0.3)
    image = np.random.default_rng(1).random((24, 20, 3)).astype(np.float32)
    for seed in range(40):
        out = colour_jitter(image, np.random.default_rng(seed), config)
        reference = _jitter_step_by_step(image, np.random.default_rng(seed), config)
        assert out.shape == (24, 20, 3) and out.dtype == np.float32
        np.testing.assert_allclose(out, reference, atol=1e-5)
    # no jitter: the image itself; grey always: three equal channels, their mean
    still = AugmentConfig(brightness=0, contrast=0, saturation=0, channel_shuffle_probability=0,
                          grey_probability=0)  # fmt: skip
    np.testing.assert_allclose(colour_jitter(image, np.random.default_rng(0), still), image, atol=1e-6)
    grey = colour_jitter(image, np.random.default_rng(0), dataclasses.replace(still, grey_probability=1))
    np.testing.assert_allclose(grey, np.repeat(image.mean(axis=2, keepdims=True), 3, axis=2), atol=1e-6)


def test_keep_freed_memory_sets_glibc_and_is_harmless_without_it(monkeypatch):
    import ctypes.util

    from cablekit.train import keep_freed_memory

    if sys.platform.startswith("linux"):
        assert keep_freed_memory() is True  # glibc accepts both mallopt settings
    monkeypatch.setattr(ctypes.util, "find_library", lambda name: None)
    assert keep_freed_memory() is False


def test_resumed_run_takes_the_same_steps_as_one_that_never_stopped(tmp_path):
    """--minutes ends a run after its first step; --resume goes on to the same weights."""
    pytest.importorskip("torch", reason="training needs PyTorch (pip install 'cablekit[train]')")
    import onnx
    from onnx import numpy_helper

    from cablekit.errors import InputError
    from cablekit.io.jsonio import read_json
    from cablekit.sim.masks import MaskDatasetConfig, read_mask_dataset, write_mask_dataset
    from cablekit.train.checkpoint import checkpoint_path
    from cablekit.train.data import AugmentConfig
    from cablekit.train.mask import TrainConfig, train_mask_model

    data = tmp_path / "data"
    write_mask_dataset(data, MaskDatasetConfig(count=4, width=64, height=64, seed=11))
    sets = [read_mask_dataset(data)]
    config = TrainConfig(
        steps=4,
        batch=2,
        eval_every=4,
        holdout=0.25,
        widths=(4, 4, 8, 8, 8),
        augment=AugmentConfig(crop=32),
        precision="float32",
    )
    whole = tmp_path / "whole" / "m.onnx"
    train_mask_model(sets, whole, config)
    split = tmp_path / "split" / "m.onnx"
    train_mask_model(sets, split, config, minutes=1e-9)  # stops after step 1
    assert read_json(split.with_suffix(".json"))["steps_done"] == 1
    ckpt = checkpoint_path(split)
    train_mask_model(sets, split, TrainConfig(), resume=ckpt, minutes=1e-9)  # step 2
    assert read_json(split.with_suffix(".json"))["steps_done"] == 2
    record = train_mask_model(sets, split, TrainConfig(), resume=ckpt)
    assert record["steps_done"] == 4 and [h["step"] for h in record["history"]] == [1, 2, 4]

    def weights(path):
        return [numpy_helper.to_array(t) for t in onnx.load(str(path)).graph.initializer]

    for a, b in zip(weights(whole), weights(split), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
    other = tmp_path / "other"
    write_mask_dataset(other, MaskDatasetConfig(count=4, width=64, height=64, seed=12))
    with pytest.raises(InputError, match="other datasets"):
        train_mask_model([read_mask_dataset(other)], split, TrainConfig(), resume=ckpt)
