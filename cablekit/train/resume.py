"""Continue training from an exported ONNX model: its weights loaded back into CableNet.

The ONNX export folds every batch norm into the convolution before it, so a
``conv_bn`` block comes back as that convolution (weights ``W``, bias ``b``)
followed by a batch norm that is the identity in eval mode (mean 0,
variance ``1 - eps``, scale 1, shift ``b``). Fine-tuning such a model keeps
the batch norms in eval mode (:func:`set_train_mode` with ``freeze_batchnorm``),
so the first step starts from exactly the exported function.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from cablekit.errors import FormatError


def onnx_conv_weights(path: Path) -> list[tuple[np.ndarray, np.ndarray | None]]:
    """``(weight, bias)`` of every ``Conv`` node of an ONNX file, in graph order."""
    import onnx
    from onnx import numpy_helper

    try:
        graph = onnx.load(str(path)).graph
    except Exception as exc:  # onnx raises DecodeError and others
        raise FormatError(f"{path}: cannot read the ONNX model ({exc})") from None
    params = {i.name: numpy_helper.to_array(i) for i in graph.initializer}
    convs = []
    for node in graph.node:
        if node.op_type != "Conv":
            continue
        if node.input[1] not in params:
            raise FormatError(f"{path}: Conv {node.name!r} has no stored weight")
        bias = params.get(node.input[2]) if len(node.input) > 2 else None
        convs.append((params[node.input[1]], bias))
    return convs


def convolutions_in_call_order(torch, model) -> list:
    """The ``Conv2d`` modules of ``model`` in the order a forward pass calls them."""
    order, hooks = [], []
    for m in model.modules():
        if isinstance(m, torch.nn.Conv2d):
            hooks.append(m.register_forward_hook(lambda mod, _i, _o: order.append(mod)))
    was_training = model.training
    with torch.no_grad():
        model.eval()(torch.zeros(1, 3, 64, 64))
    model.train(was_training)
    for h in hooks:
        h.remove()
    return order


def load_onnx_weights(torch, model, path: Path) -> None:
    """Load the (batch-norm folded) weights of the ONNX file ``path`` into ``model`` in place.

    Raises
    ------
    FormatError
        When the file's convolutions do not match the model's (count or shapes).
    """
    convs = onnx_conv_weights(path)
    modules = convolutions_in_call_order(torch, model)
    if len(convs) != len(modules):
        raise FormatError(
            f"{path}: {len(convs)} convolutions, the network has {len(modules)} (other widths?)"
        )
    norms = _batchnorm_after(torch, model)
    with torch.no_grad():
        for k, (module, (weight, bias)) in enumerate(zip(modules, convs, strict=True)):
            if tuple(weight.shape) != tuple(module.weight.shape):
                raise FormatError(
                    f"{path}: convolution {k} has shape {weight.shape}, "
                    f"the network expects {tuple(module.weight.shape)}"
                )
            module.weight.copy_(torch.from_numpy(np.array(weight)))
            b = (
                torch.from_numpy(np.array(bias))
                if bias is not None
                else torch.zeros(weight.shape[0])
            )
            norm = norms.get(id(module))
            if norm is None:
                module.bias.copy_(b)
                continue
            norm.weight.fill_(1.0)
            norm.bias.copy_(b)
            norm.running_mean.zero_()
            norm.running_var.fill_(1.0 - norm.eps)


def _batchnorm_after(torch, model) -> dict:
    """``id(conv) -> BatchNorm2d`` for every convolution directly followed by a batch norm."""
    pairs = {}
    for m in model.modules():
        if isinstance(m, torch.nn.Sequential):
            children = list(m.children())
            for a, b in itertools.pairwise(children):
                if isinstance(a, torch.nn.Conv2d) and isinstance(b, torch.nn.BatchNorm2d):
                    pairs[id(a)] = b
    return pairs


def set_train_mode(torch, model, freeze_batchnorm: bool) -> None:
    """``model.train()``, with the batch norms kept in eval mode when ``freeze_batchnorm``."""
    model.train()
    if freeze_batchnorm:
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.eval()
