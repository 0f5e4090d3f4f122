"""``handwrite train``: the parser, the settings it makes, and the command."""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from collections.abc import Sequence
from pathlib import Path

import torch

from handwriting import argtypes
from handwriting.errors import DatasetError, ModelError
from handwriting.models import atomic_torch_save, save_model
from handwriting.training.data import load_training_data
from handwriting.training.loop import train
from handwriting.training.network import _pretrain_conv
from handwriting.training.settings import (
    AUGMENTATIONS,
    LOSSES,
    PATH_TIME_WEIGHT,
    STYLES,
    GenSpec,
    TrainConfig,
    source_style,
)


def _augment_list(text: str) -> list[str]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    if text.strip().lower() == "none":
        return []
    bad = [n for n in names if n not in AUGMENTATIONS]
    if bad or not names:
        raise argparse.ArgumentTypeError(
            f"unknown augmentation {', '.join(bad) or text!r} (choose from {', '.join(AUGMENTATIONS)}, or none)"
        )
    return names


def _hidden_list(text: str) -> list[int]:
    try:
        v = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated layer sizes, got {text!r}") from None
    if not v or any(h <= 0 for h in v):
        raise argparse.ArgumentTypeError(f"expected positive layer sizes, got {text!r}")
    return v


def _style_names(text: str) -> list[str]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    bad = [n for n in names if n not in STYLES]
    if bad or not names or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(
            f"bad style list {text!r} (comma-separated, each once, from {', '.join(STYLES)})"
        )
    return names


def _style_list_or_auto(text: str) -> list[str] | None:
    low = text.strip().lower()
    if low == "auto":
        return None
    if low == "none":
        return []
    return _style_names(text)


def _style_list_or_all(text: str) -> list[str] | None:
    return None if text.strip().lower() == "all" else _style_names(text)


def _gen_spec(text: str) -> GenSpec:
    try:
        return GenSpec.parse(text)
    except DatasetError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _output_arguments(p: argparse.ArgumentParser) -> None:
    """The model file, the run folder and resuming."""
    p.add_argument("--out", type=Path, required=True, help="model file to write (.pt)")
    p.add_argument("--run-dir", type=Path, default=None, help="checkpoints and logs (default runs/<out stem>)")
    p.add_argument("--resume", action="store_true", help="continue from the run folder's checkpoint")


def _network_arguments(p: argparse.ArgumentParser) -> None:
    """The network: architecture, pooling, the convolutions' training, the head."""
    p.add_argument("--arch", choices=("imednet", "cimednet"), default="cimednet")
    p.add_argument(
        "--pooling",
        dest="pooling",
        action="store_true",
        default=True,
        help="CIMEDNet with max-pooling after each convolution (default; ~0.7 M parameters)",
    )
    p.add_argument(
        "--no-pooling",
        dest="pooling",
        action="store_false",
        help="the authors' unpooled CIMEDNet (12.4 M parameters, ~10x slower)",
    )
    p.add_argument("--freeze-conv", action="store_true", help="keep the pre-trained convolutions fixed")
    p.add_argument(
        "--conv-lr-scale",
        type=argtypes.positive_float,
        default=1.0,
        help="learning rate of the convolutions relative to --lr (end to end; default 1)",
    )
    p.add_argument("--hidden", type=_hidden_list, default=None, help="hidden layer sizes, e.g. 600,200,20,35")
    p.add_argument("--activation", choices=("tanh", "relu", "gelu", "silu", "elu"), default="tanh")
    p.add_argument("--dropout", type=argtypes.fraction, default=0.0)
    p.add_argument("--batchnorm", action="store_true")


def _pretraining_arguments(p: argparse.ArgumentParser) -> None:
    """Pre-training the convolutions and starting from an earlier model."""
    p.add_argument("--mnist", type=Path, default=None, help="MNIST IDX folder for pre-training the convolutions")
    p.add_argument(
        "--pretrained-conv", type=Path, default=None, help="classifier file of an earlier run (runs/*/classifier.pt)"
    )
    p.add_argument("--no-pretrain", action="store_true", help="random convolutions, no pre-training")
    p.add_argument(
        "--init",
        type=Path,
        default=None,
        metavar="MODEL",
        help="start from this model file's weights (fine-tuning; same architecture and styles)",
    )
    p.add_argument("--pretrain-epochs", type=argtypes.positive_int, default=10)
    p.add_argument(
        "--pretrain-only",
        action="store_true",
        help="only pre-train the digit classifier (MNIST with --mnist, else synthetic) and write it to --out",
    )


def _data_arguments(p: argparse.ArgumentParser) -> None:
    """The training data: dataset files, generated sets, the split."""
    p.add_argument("--data", type=Path, nargs="+", default=[], help="dataset files (handwrite dataset) to train on")
    p.add_argument(
        "--gen",
        type=_gen_spec,
        action="append",
        default=[],
        help="generate a training set: 'per_digit=2000,seed=0[,width=..,width_jitter=..,sigma=..,"
        "salt_pepper=..,antialias=..]' (s-MNIST, paper style) or 'variant=human,per_digit=2000,seed=7"
        "[,augment=0.3,workers=2]' (human style) (repeatable; default, without --data: per_digit=2000,seed=0)",
    )
    p.add_argument("--split-seed", type=argtypes.seed, default=0, help="seed of the 70/15/15 split")


def _optimisation_arguments(p: argparse.ArgumentParser) -> None:
    """Epochs, early stopping, the optimiser, its schedule and the loss."""
    p.add_argument("--epochs", type=argtypes.positive_int, default=300)
    p.add_argument(
        "--patience",
        type=argtypes.positive_int,
        default=60,
        help="early stop after this many epochs without improvement",
    )
    p.add_argument("--batch-size", type=argtypes.positive_int, default=128)
    p.add_argument("--lr", type=argtypes.positive_float, default=1e-3)
    p.add_argument("--weight-decay", type=argtypes.nonneg_float, default=1e-4)
    p.add_argument("--warmup-epochs", type=argtypes.nonneg_float, default=3.0)
    p.add_argument("--optimizer", choices=("adamw", "adam"), default="adamw")
    p.add_argument("--schedule", choices=("cosine", "constant"), default="cosine")
    p.add_argument(
        "--loss",
        choices=LOSSES,
        default="trajectory",
        help="params: MSE on scaled parameters (the authors); trajectory: mean px distance of the roll-out; "
        "both; path: mean px distance of the roll-out and the true path both resampled by arc length "
        f"(+ {PATH_TIME_WEIGHT} x trajectory; validation by arc length too)",
    )
    p.add_argument("--traj-weight", type=argtypes.positive_float, default=1.0)


def _augmentation_and_style_arguments(p: argparse.ArgumentParser) -> None:
    """On-the-fly augmentation and the network's style codes."""
    p.add_argument(
        "--augment",
        type=_augment_list,
        default=[],
        help=f"on-the-fly augmentations, comma-separated: {', '.join(AUGMENTATIONS)}",
    )
    p.add_argument(
        "--aug-prob", type=argtypes.fraction, default=0.5, help="probability of each augmentation per sample"
    )
    p.add_argument(
        "--augment-styles",
        type=_style_list_or_all,
        default=None,
        help=f"styles whose samples get --augment, comma-separated ({', '.join(STYLES)}; default all)",
    )
    p.add_argument(
        "--styles",
        type=_style_list_or_auto,
        default=None,
        help="the network's style codes, comma-separated in order, 'none' for no style input, or 'auto' "
        "(default: the sources' styles when they differ; files and sets of variant human are 'human', "
        "the paper's variants 'paper')",
    )
    p.add_argument(
        "--default-style",
        choices=STYLES,
        default=None,
        help="the model's default style (default: human when it is a code, else the first)",
    )


def _ink_arguments(p: argparse.ArgumentParser) -> None:
    """Real MNIST images without pen paths, trained with the ink loss."""
    p.add_argument(
        "--ink-mnist",
        type=Path,
        default=None,
        metavar="DIR",
        help="MNIST IDX folder: also train on real images without pen paths, with the ink loss (chamfer "
        "distance to the ink's medial axis; evaluation indices left out)",
    )
    p.add_argument(
        "--ink-count", type=argtypes.positive_int, default=20000, help="MNIST training images for the ink loss"
    )
    p.add_argument(
        "--ink-val-count", type=argtypes.positive_int, default=1000, help="MNIST test images validating the ink loss"
    )
    p.add_argument("--ink-batch", type=argtypes.positive_int, default=64, help="real images per step")
    p.add_argument("--ink-weight", type=argtypes.positive_float, default=1.0, help="weight of the ink loss")


def _run_arguments(p: argparse.ArgumentParser) -> None:
    """Seed, threads, logging and --debug."""
    p.add_argument("--seed", type=argtypes.seed, default=0)
    p.add_argument("--threads", type=argtypes.positive_int, default=None, help="torch threads (default min(2, CPUs))")
    p.add_argument("--log-every", type=argtypes.positive_int, default=10, help="epochs between status lines")
    p.add_argument("--debug", action="store_true")


def train_parser(parser_cls: type) -> argparse.ArgumentParser:
    """The parser of ``handwrite train`` (``parser_cls``: the command's ArgumentParser class): its
    options in groups, in the order ``--help`` lists them."""
    p = parser_cls(
        prog="handwrite train",
        description="Train IMEDNet or CIMEDNet to map digit images to DMPs; writes one self-describing model file.",
    )
    for add in (
        _output_arguments,
        _network_arguments,
        _pretraining_arguments,
        _data_arguments,
        _optimisation_arguments,
        _augmentation_and_style_arguments,
        _ink_arguments,
        _run_arguments,
    ):
        add(p)
    return p


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    pretrain = "none" if args.no_pretrain else "auto"
    return TrainConfig(
        arch=args.arch,
        pooling=args.pooling,
        hidden=args.hidden,
        activation=args.activation,
        dropout=args.dropout,
        batchnorm=args.batchnorm,
        freeze_conv=args.freeze_conv,
        conv_lr_scale=args.conv_lr_scale,
        pretrain=pretrain,
        mnist_dir=str(args.mnist) if args.mnist else None,
        pretrained_conv=str(args.pretrained_conv) if args.pretrained_conv else None,
        pretrain_epochs=args.pretrain_epochs,
        data=[str(d) for d in args.data],
        gen=list(args.gen),
        split_seed=args.split_seed,
        epochs=args.epochs,
        patience=args.patience,
        batch_size=args.batch_size,
        lr=args.lr,
        weight_decay=args.weight_decay,
        warmup_epochs=args.warmup_epochs,
        optimizer=args.optimizer,
        schedule=args.schedule,
        loss=args.loss,
        traj_weight=args.traj_weight,
        augment=list(args.augment),
        aug_prob=args.aug_prob,
        seed=args.seed,
        threads=args.threads or max(1, min(2, os.cpu_count() or 1)),
        styles=args.styles,
        default_style=args.default_style,
        augment_styles=args.augment_styles,
        init_model=str(args.init) if args.init else None,
        ink_mnist=str(args.ink_mnist) if args.ink_mnist else None,
        ink_count=args.ink_count,
        ink_val_count=args.ink_val_count,
        ink_batch=args.ink_batch,
        ink_weight=args.ink_weight,
    )


def _check_inputs(args: argparse.Namespace) -> list[str]:
    """Refuse, before any work, what would fail later; returns the dataset files' variants."""
    from handwriting.datasets import load_dataset
    from handwriting.outpaths import check_output_file

    check_output_file(args.out, "model path")
    variants = [str(load_dataset(d).variant) for d in args.data]  # fail fast, before any pre-training
    for folder in (args.mnist, args.ink_mnist):
        if folder is not None and not folder.is_dir():
            raise DatasetError(f"MNIST folder {str(folder)!r} does not exist")
    if args.pretrained_conv is not None and not args.pretrained_conv.is_file():
        raise ModelError(f"pre-trained classifier file {str(args.pretrained_conv)!r} does not exist")
    if args.init is not None and not args.init.is_file():
        raise ModelError(f"model file to start from {str(args.init)!r} does not exist")
    return variants


def _pretrain_only(cfg: TrainConfig, out: Path, run_dir: Path) -> int:
    torch.set_num_threads(cfg.threads)
    data = None if cfg.mnist_dir else load_training_data(cfg, progress=True)
    d = _pretrain_conv(
        dataclasses.replace(cfg, pretrained_conv=None), data, run_dir, lambda s: print(s, file=sys.stderr, flush=True)
    )
    atomic_torch_save(d, out)
    print(f"wrote {out} (digit classifier, {d['source']}, held-out accuracy {d['test_accuracy']:.4f})")
    return 0


def cli_train(argv: Sequence[str], parser_cls: type) -> int:
    """``handwrite train``: returns the exit status (errors raise typed exceptions). Under
    ``torchrun`` every rank trains its share and rank 0 writes the model file."""
    from handwriting.training.distributed import Ranks

    args = train_parser(parser_cls).parse_args(list(argv))
    out: Path = args.out
    variants = _check_inputs(args)
    cfg = config_from_args(args)
    gens = cfg.gen if (cfg.gen or cfg.data) else [GenSpec()]
    cfg.resolve_styles([source_style(v) for v in variants] + [g.code for g in gens])  # fail fast too
    run_dir = args.run_dir or Path("runs") / out.stem
    ranks = Ranks.from_env()
    try:
        if args.pretrain_only:
            return _pretrain_only(cfg, out, run_dir) if ranks.main else 0
        res = train(cfg, run_dir=run_dir, resume=args.resume, progress=True, log_every=args.log_every, ranks=ranks)
    finally:
        ranks.close()
    if not ranks.main:
        return 0
    save_model(res.model, out)
    by = res.model.info["metrics"].get("val_mean_point_distance_px_by_style", {})
    per = " (" + ", ".join(f"{k} {v:.4f}" for k, v in by.items()) + ")" if len(by) > 1 else ""
    styles = f"; styles {', '.join(res.model.styles)}, default {res.model.default_style}" if res.model.styles else ""
    print(
        f"wrote {out} ({res.model.arch}, {res.model.n_parameters} parameters): best validation "
        f"{res.best_val_px:.4f} px mean point distance{per} at epoch {res.best_epoch}, {len(res.history)} epochs, "
        f"{res.seconds:.0f} s{' (stopped early)' if res.stopped_early else ''}{styles}"
    )
    return 0
