"""Where a run's network starts: pre-trained convolutions, or a model file to fine-tune; and its
learning-rate schedule."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from torch import nn

from handwriting.errors import ModelError
from handwriting.models import CIMEDNet, HandwritingModel, atomic_torch_save, build_network
from handwriting.training.data import TrainingData
from handwriting.training.settings import CLASSIFIER_NAME, TrainConfig


def _pretrain_conv(cfg: TrainConfig, data: TrainingData | None, run_dir: Path, log: Callable[[str], None]) -> dict:
    """Pre-trained classifier dict (:meth:`handwriting.mnist.PretrainResult.to_dict`)."""
    from handwriting import mnist

    if cfg.pretrained_conv:
        d = mnist.load_classifier_file(cfg.pretrained_conv)
        log(
            f"pre-trained convolutions from {cfg.pretrained_conv} ({d.get('source')}, accuracy {d.get('test_accuracy')})"
        )
        return d
    pcfg = mnist.PretrainConfig(epochs=cfg.pretrain_epochs, seed=cfg.seed)
    if cfg.mnist_dir:
        imgs, labels, _ = mnist.load_mnist(cfg.mnist_dir, "train", exclude_eval=True)
        timgs, tlabels, _ = mnist.load_mnist(cfg.mnist_dir, "test")
        log(f"pre-training the convolutions as an MNIST classifier on {len(imgs)} images, {pcfg.epochs} epochs")
        res = mnist.pretrain_classifier(
            mnist.pad_to_40(imgs), labels, pcfg, test=(mnist.pad_to_40(timgs), tlabels), source="mnist"
        )
    else:
        log("no MNIST folder given: pre-training the convolutions on the labelled synthetic training digits")
        assert data is not None
        tr, va = data.train_idx, data.val_idx
        res = mnist.pretrain_classifier(
            np.clip(data.images[tr], 0, 1),
            data.labels[tr],
            pcfg,
            test=(np.clip(data.images[va], 0, 1), data.labels[va]),
            source="synthetic",
        )
    log(
        f"classifier: {res.source}, {res.n_train} images, held-out accuracy {res.test_accuracy:.4f}, {res.seconds:.0f} s"
    )
    d = res.to_dict()
    atomic_torch_save(d, run_dir / CLASSIFIER_NAME)
    return d


def _lr_lambda(cfg: TrainConfig, steps_per_epoch: int) -> Callable[[int], float]:
    total = cfg.epochs * steps_per_epoch
    warm = max(1, int(cfg.warmup_epochs * steps_per_epoch))

    def f(step: int) -> float:
        if step < warm:
            return (step + 1) / warm
        if cfg.schedule == "constant":
            return 1.0
        t = min(1.0, (step - warm) / max(1, total - warm))
        return cfg.min_lr_ratio + (1 - cfg.min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * t))

    return f


def _load_init_model(cfg: TrainConfig, arch_kwargs: dict, styles: list[str]) -> HandwritingModel:
    """The model file ``cfg.init_model``, checked against the run's architecture and styles."""
    from handwriting.models import load_model

    assert cfg.init_model is not None
    path = Path(cfg.init_model)
    if not path.is_file():
        raise ModelError(f"model file to start from {str(path)!r} does not exist")
    init = load_model(path)
    want, have = dict(arch_kwargs), dict(init.arch_kwargs)
    if cfg.hidden is None:  # the default sizes: compare with what the network really has
        have.pop("hidden", None)
        want.pop("hidden", None)
    diff = sorted(k for k in set(want) | set(have) if want.get(k) != have.get(k))
    if init.arch != cfg.arch or diff:
        raise ModelError(
            f"cannot start from {str(path)!r}: it is a {init.arch} with other settings "
            f"({', '.join(diff) or 'arch'}) than this run"
        )
    if list(init.styles) != list(styles):
        raise ModelError(
            f"cannot start from {str(path)!r}: its styles ({', '.join(init.styles) or 'none'}) differ "
            f"from this run's ({', '.join(styles) or 'none'})"
        )
    return init


def start_network(
    cfg: TrainConfig,
    arch_kwargs: dict,
    init: HandwritingModel | None,
    data: TrainingData,
    run_dir: Path,
    say: Callable[[str], None],
    *,
    resuming: bool,
    pretrain: bool = True,
) -> tuple[nn.Module, dict | None]:
    """A fresh network for ``cfg`` and what its start is recorded as: ``init``'s weights
    (fine-tuning), pre-trained convolutions (:func:`_pretrain_conv`; skipped when ``pretrain`` is
    False, e.g. on the ranks of a data-parallel run that receive rank 0's weights), or random
    weights. When ``resuming`` the checkpoint provides the weights and the record."""
    net = build_network(cfg.arch, **arch_kwargs)
    pre_info: dict | None = None
    if init is not None:
        net.load_state_dict(init.net.state_dict())
        for p in net.parameters():
            p.requires_grad_(True)
        pre_info = {
            "initialised_from": Path(str(cfg.init_model)).name,
            "its_pretraining": init.info.get("pretraining"),
            "its_data": (init.info.get("data") or {}).get("sources"),
            "its_training": {
                k: (init.info.get("training") or {}).get(k) for k in ("epochs_run", "best_epoch", "seconds")
            },
        }
        say(f"initialised from {cfg.init_model} (fine-tuning; no convolution pre-training)")
    elif isinstance(net, CIMEDNet) and not resuming and cfg.pretrain == "auto" and pretrain:
        pre = _pretrain_conv(cfg, data, run_dir, say)
        net.load_conv_from(pre["state_dict"])
        pre_info = {k: v for k, v in pre.items() if k != "state_dict"}
    if isinstance(net, CIMEDNet) and cfg.freeze_conv:
        for p in net.conv_parameters():
            p.requires_grad_(False)
    return net, pre_info


def make_optimizer(cfg: TrainConfig, net: nn.Module) -> torch.optim.Optimizer:
    """AdamW or Adam over one parameter group, or two when the convolutions learn at their own
    rate (``cfg.conv_lr_scale``).

    ``foreach=True``: torch's multi-tensor update, which on CPU torch would otherwise skip for its
    per-parameter loop; the same arithmetic (the same weights bit for bit, tested) in about half
    the time (the shipped network's 0.72 M parameters: 6.2-8.2 -> 3.2-3.8 ms CPU a step)."""
    conv_ids = (
        {id(p) for p in net.conv_parameters()} if isinstance(net, CIMEDNet) and cfg.conv_lr_scale != 1.0 else set()
    )
    groups = [{"params": [p for p in net.parameters() if p.requires_grad and id(p) not in conv_ids], "lr": cfg.lr}]
    conv_trainable = [p for p in net.parameters() if p.requires_grad and id(p) in conv_ids]
    if conv_trainable:
        groups.append({"params": conv_trainable, "lr": cfg.lr * cfg.conv_lr_scale})
    opt_cls = torch.optim.AdamW if cfg.optimizer == "adamw" else torch.optim.Adam
    return opt_cls(groups, lr=cfg.lr, weight_decay=cfg.weight_decay, foreach=True)
