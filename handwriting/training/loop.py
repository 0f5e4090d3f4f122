"""The training loop, :func:`train`: data, network, optimiser, then epochs of shuffled batches,
validation, a checkpoint and a log line each; the best-validation weights become the model.

Determinism: the epoch's shuffling and augmentation draw from generators seeded by
``(seed, epoch)``; dropout from torch's global generator, saved in the checkpoint. Under
``torchrun`` the ranks share each global batch (:mod:`handwriting.training.distributed`).
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from handwriting import dmp as dmpmod
from handwriting.errors import ModelError
from handwriting.models import HUMAN_STYLE, HandwritingModel, ParamScaler, atomic_torch_save, count_parameters
from handwriting.training.augment import augment_batch
from handwriting.training.checkpoint import read_checkpoint
from handwriting.training.data import TrainingData, load_training_data
from handwriting.training.distributed import Ranks
from handwriting.training.ink import InkData, load_ink_data
from handwriting.training.losses import _batch_loss, _InkBatch, resample_arclength_torch
from handwriting.training.network import _load_init_model, _lr_lambda, make_optimizer, start_network
from handwriting.training.settings import CHECKPOINT_NAME, TrainConfig, TrainResult
from handwriting.training.validation import _val_by_style, _validate, _validate_ink


@dataclass
class _Tensors:
    """The split as tensors: training images, true paths, scaled targets, style codes, paths
    resampled by arc length (``"path"`` loss) and the augmentation mask; the same for validation."""

    x_tr: torch.Tensor
    t_tr: torch.Tensor
    s_tr: torch.Tensor
    c_tr: torch.Tensor | None
    p_tr: torch.Tensor | None
    x_va: torch.Tensor
    t_va: torch.Tensor
    c_va: torch.Tensor | None
    p_va: torch.Tensor | None
    va_styles: np.ndarray
    aug_mask: torch.Tensor | None


@dataclass
class _InkTensors:
    """The real images of the ink loss as tensors (training and validation) and their style code."""

    x: torch.Tensor
    p: torch.Tensor
    m: torch.Tensor
    vx: torch.Tensor
    vp: torch.Tensor
    vm: torch.Tensor
    code: int | None
    vc: torch.Tensor | None


@dataclass
class _State:
    """What changes from epoch to epoch (and is saved in the checkpoint)."""

    best_state: dict
    history: list[dict] = field(default_factory=list)
    start_epoch: int = 0
    best_val: float = math.inf
    best_epoch: int = -1
    bad_epochs: int = 0
    prior_seconds: float = 0.0


@dataclass
class _Run:
    """Everything one :func:`train` call works with."""

    cfg: TrainConfig
    ranks: Ranks
    data: TrainingData
    ink: InkData | None
    styles: list[str]
    default_style: str | None
    arch_kwargs: dict
    scaler: ParamScaler
    net: nn.Module
    model: nn.Module
    opt: torch.optim.Optimizer
    sched: torch.optim.lr_scheduler.LambdaLR
    pre_info: dict | None
    t: _Tensors
    ink_t: _InkTensors | None
    state: _State
    say: Callable[[str], None]


# ------------------------------------------------------------------------------------ set-up

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameters (malloc.h)


def keep_freed_memory() -> bool:
    """Have glibc's malloc serve blocks up to 32 MiB from its heap and keep what is freed there
    (up to 1 GiB), so that a training step's large tensors (the first convolution's output and
    its gradient are 10 MiB each at 192 images) reuse memory instead of each mapping fresh pages
    from the kernel, which zeroes them, and unmapping them again: the shipped recipe's step spent
    10-18 ms of system CPU in that (about a tenth of it), now under 1 ms. The same arithmetic.
    Process-wide: it stays after training. Returns False where the C library has no ``mallopt``
    (not glibc) or refuses the values."""
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError, TypeError):
        return False
    return bool(mallopt(_M_MMAP_THRESHOLD, 32 << 20)) & bool(mallopt(_M_TRIM_THRESHOLD, 1 << 30))


def _load_data(
    cfg: TrainConfig, ckpt: dict | None, progress: bool, say: Callable[[str], None]
) -> tuple[TrainingData, InkData | None]:
    """The pool and the ink images, checked against the checkpoint's fingerprints."""
    data = load_training_data(cfg, progress=progress)
    if ckpt is not None and ckpt.get("data_fingerprint") != data.fingerprint:
        raise ModelError("the training data differ from the checkpoint's (files changed?)")
    ink = load_ink_data(cfg) if cfg.ink_mnist else None
    if ckpt is not None and ink is not None and ckpt.get("ink_fingerprint") != ink.fingerprint:
        raise ModelError("the real images for the ink loss differ from the checkpoint's (MNIST files changed?)")
    if ink is not None:
        say(
            f"ink loss on {len(ink.images)} MNIST training images ({ink.description['skipped']} skipped), "
            f"validated on {len(ink.val_images)} MNIST test images"
        )
    return data, ink


def _tensors(cfg: TrainConfig, data: TrainingData, scaler: ParamScaler, styles: list[str]) -> _Tensors:
    tr, va = data.train_idx, data.val_idx
    t_tr = torch.from_numpy(data.trajectories[tr])
    t_va = torch.from_numpy(np.ascontiguousarray(data.trajectories[va]))
    codes_all = torch.from_numpy(data.style_indices(styles)) if styles else None
    aug_mask = None  # which training samples the on-the-fly augmentation may touch (None: all)
    if cfg.augment and cfg.augment_styles is not None:
        aug_mask = torch.from_numpy(np.isin(data.sample_styles[tr], cfg.augment_styles))
    # The "path" loss compares with the targets resampled by arc length: once, here.
    return _Tensors(
        x_tr=torch.from_numpy(data.images[tr]),
        t_tr=t_tr,
        s_tr=torch.from_numpy(scaler.scale(data.dmp[tr], dmpmod.DEFAULT).astype(np.float32)),
        c_tr=None if codes_all is None else codes_all[torch.from_numpy(tr)],
        p_tr=resample_arclength_torch(t_tr) if cfg.loss == "path" else None,
        x_va=torch.from_numpy(np.ascontiguousarray(data.images[va])),
        t_va=t_va,
        c_va=None if codes_all is None else codes_all[torch.from_numpy(va)],
        p_va=resample_arclength_torch(t_va) if cfg.loss == "path" else None,
        va_styles=data.sample_styles[va],
        aug_mask=aug_mask,
    )


def _ink_tensors(ink: InkData | None, styles: list[str]) -> _InkTensors | None:
    if ink is None:
        return None
    code = styles.index(HUMAN_STYLE) if styles else None
    vx = torch.from_numpy(ink.val_images)
    vc = None if code is None else torch.full((len(vx),), code, dtype=torch.int64)
    return _InkTensors(
        torch.from_numpy(ink.images),
        torch.from_numpy(ink.points),
        torch.from_numpy(ink.mask),
        vx,
        torch.from_numpy(ink.val_points),
        torch.from_numpy(ink.val_mask),
        code,
        vc,
    )


def _restore(ckpt: dict | None, run: _Run, path: Path) -> None:
    """Continue from ``ckpt``: weights, optimiser, schedule, history, best so far, RNG."""
    if ckpt is None:
        return
    run.net.load_state_dict(ckpt["net"])
    run.opt.load_state_dict(ckpt["optimizer"])
    run.sched.load_state_dict(ckpt["scheduler"])
    st = run.state
    st.history = list(ckpt["history"])
    st.start_epoch = int(ckpt["epoch"])
    st.best_val, st.best_epoch, st.bad_epochs = (
        float(ckpt["best_val"]),
        int(ckpt["best_epoch"]),
        int(ckpt["bad_epochs"]),
    )
    st.best_state = ckpt["best_state"]
    st.prior_seconds = float(ckpt.get("seconds", 0.0))
    torch.set_rng_state(ckpt["torch_rng"])
    run.say(
        f"resuming {str(path)!r} after epoch {st.start_epoch} (best val {st.best_val:.4f} px at epoch {st.best_epoch})"
    )


def _setup(
    cfg: TrainConfig, run_dir: Path, ckpt: dict | None, ranks: Ranks, progress: bool, say: Callable[[str], None]
) -> _Run:
    """Data, styles, scaling, network, optimiser and schedule of a run (restored from ``ckpt``)."""
    keep_freed_memory()
    data, ink = _load_data(cfg, ckpt, progress, say)
    tr = data.train_idx
    styles, default_style = cfg.resolve_styles(data.sample_styles.tolist())
    arch_kwargs = cfg.arch_kwargs(len(styles))
    if ink is not None and styles and HUMAN_STYLE not in styles:
        raise ModelError(
            f"the ink loss reads real images in the {HUMAN_STYLE!r} style, which is not one of the styles "
            f"({', '.join(styles)})"
        )
    init = _load_init_model(cfg, arch_kwargs, styles) if cfg.init_model and ckpt is None else None
    if ckpt is not None:
        scaler = ParamScaler.from_dict(ckpt["scaler"])
    elif init is not None:
        scaler = init.scaler  # the output layer keeps the meaning it was trained with
    else:
        scaler = ParamScaler.fit(data.dmp[tr], dmpmod.DEFAULT)
    net, pre_info = start_network(
        cfg, arch_kwargs, init, data, run_dir, say, resuming=ckpt is not None, pretrain=ranks.main
    )
    if ckpt is not None:
        pre_info = ckpt.get("pretraining")
    opt = make_optimizer(cfg, net)
    t = _tensors(cfg, data, scaler, styles)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, _lr_lambda(cfg, math.ceil(len(tr) / cfg.batch_size)))
    state = _State(best_state={k: v.clone() for k, v in net.state_dict().items()})
    run = _Run(
        cfg,
        ranks,
        data,
        ink,
        styles,
        default_style,
        arch_kwargs,
        scaler,
        net,
        net,
        opt,
        sched,
        pre_info,
        t,
        _ink_tensors(ink, styles),
        state,
        say,
    )
    _restore(ckpt, run, run_dir / CHECKPOINT_NAME)
    ranks.sync_rng()
    net.to(ranks.device)
    run.model = ranks.wrap(net)
    return run


def _describe(run: _Run) -> str:
    cfg, styles = run.cfg, run.styles
    return (
        f"training {cfg.arch}{' pooled' if cfg.arch == 'cimednet' and cfg.pooling else ''}"
        f"{' (frozen convolutions)' if cfg.freeze_conv else ''}: {count_parameters(run.net)} parameters "
        f"({count_parameters(run.net, trainable_only=True)} trainable), {len(run.data.train_idx)} train / "
        f"{len(run.data.val_idx)} val samples, "
        f"loss {cfg.loss}, augment {','.join(cfg.augment) or 'none'}"
        f"{' (' + ','.join(cfg.augment_styles) + ' samples only)' if cfg.augment and cfg.augment_styles is not None else ''}, "
        f"styles {','.join(styles) + ' (default ' + str(run.default_style) + ')' if styles else 'none'}"
        + (f"; data-parallel on {run.ranks.world} ranks" if run.ranks.world > 1 else "")
    )


# ------------------------------------------------------------------------------------ one epoch


def _step(run: _Run, idx: torch.Tensor, gen: torch.Generator) -> float:
    """One optimiser step on the global batch ``idx`` (this rank's share of it); returns the
    batch's loss weighted by this rank's share."""
    cfg, t, ranks, dev = run.cfg, run.t, run.ranks, run.ranks.device
    xb = t.x_tr[idx]
    if cfg.augment:  # the whole global batch, so that every rank makes the same draws
        aug = augment_batch(xb, cfg.augment, gen, cfg.aug_prob)
        xb = aug if t.aug_mask is None else torch.where(t.aug_mask[idx][:, None, None], aug, xb)
    own, share = ranks.share(torch.arange(len(idx)))
    ink_batch, ink_share = None, share
    if run.ink_t is not None:
        it = run.ink_t
        j = torch.randint(len(it.x), (cfg.ink_batch,), generator=gen)
        j, ink_share = ranks.share(j)
        ink_batch = _InkBatch(it.x[j].to(dev), it.p[j].to(dev), it.m[j].to(dev), it.code)
    sel = idx[own] if ranks.world > 1 else idx
    xb = xb[own] if ranks.world > 1 else xb
    loss = _batch_loss(
        run.model,
        run.scaler,
        cfg,
        xb.to(dev),
        None if t.c_tr is None else t.c_tr[sel].to(dev),
        t.s_tr[sel].to(dev),
        t.t_tr[sel].to(dev),
        None if t.p_tr is None else t.p_tr[sel].to(dev),
        ink_batch,
        shares=None if ranks.world == 1 else (share, ink_share),
    )
    if ranks.world > 1:  # DDP averages the gradients over the ranks; the shares make it a sum
        loss = loss * ranks.world
    run.opt.zero_grad(set_to_none=True)
    loss.backward()
    run.opt.step()
    run.sched.step()
    return float(loss.detach()) / ranks.world


def _train_epoch(run: _Run, epoch: int) -> float:
    """One pass over the shuffled training samples; returns the mean training loss."""
    cfg = run.cfg
    run.model.train()
    gen = torch.Generator().manual_seed(cfg.seed * 100003 + epoch)
    perm = torch.randperm(len(run.data.train_idx), generator=gen)
    total, count = 0.0, 0
    for i in range(0, len(perm), cfg.batch_size):
        idx = perm[i : i + cfg.batch_size]
        if cfg.batchnorm and (len(idx) < 2 or run.ranks.min_share(len(idx)) < 2):
            continue
        total += _step(run, idx, gen) * len(idx)
        count += len(idx)
    return run.ranks.total(total) / max(count, 1)


def _validate_epoch(run: _Run) -> tuple[float, dict[str, float], float | None]:
    """The early-stopping figure, each style's figure and the ink figure (None without), px;
    the rows split between the ranks."""
    t, ranks, net = run.t, run.ranks, run.net
    r = ranks.rows(len(t.x_va))
    dist = _validate(
        net,
        t.x_va[r],
        t.t_va[r],
        run.scaler,
        None if t.c_va is None else t.c_va[r],
        paths=None if t.p_va is None else t.p_va[r],
    )
    val, val_by = _val_by_style(ranks.gather(dist), t.va_styles)
    val_ink = None
    if run.ink_t is not None:  # one more term of the early-stopping mean
        it = run.ink_t
        r = ranks.rows(len(it.vx))
        part = _validate_ink(net, it.vx[r], it.vp[r], it.vm[r], run.scaler, None if it.vc is None else it.vc[r])
        val_ink = float(ranks.gather(part).mean())
        val = float(np.mean([*val_by.values(), val_ink]))
    return val, val_by, val_ink


def _checkpoint(run: _Run, epoch: int, elapsed: float) -> dict:
    st = run.state
    return {
        "config": run.cfg.to_dict(),
        "epoch": epoch + 1,
        "net": run.net.state_dict(),
        "optimizer": run.opt.state_dict(),
        "scheduler": run.sched.state_dict(),
        "history": st.history,
        "best_val": st.best_val,
        "best_epoch": st.best_epoch,
        "bad_epochs": st.bad_epochs,
        "best_state": st.best_state,
        "scaler": run.scaler.to_dict(),
        "styles": run.styles,
        "default_style": run.default_style,
        "torch_rng": torch.get_rng_state(),
        "data_fingerprint": run.data.fingerprint,
        "ink_fingerprint": None if run.ink is None else run.ink.fingerprint,
        "pretraining": run.pre_info,
        "seconds": elapsed,
    }


def _epoch(run: _Run, epoch: int, run_dir: Path, t_start: float) -> dict:
    """Train, validate, keep the best weights, write the checkpoint and the log line (rank 0)."""
    t_ep = time.perf_counter()
    train_loss = _train_epoch(run, epoch)
    val, val_by, val_ink = _validate_epoch(run)
    if not math.isfinite(val):
        raise ModelError(f"training diverged at epoch {epoch + 1} (validation distance {val}); lower the learning rate")
    st = run.state
    if val < st.best_val:
        st.best_val, st.best_epoch, st.bad_epochs = val, epoch + 1, 0
        st.best_state = {k: v.detach().clone() for k, v in run.net.state_dict().items()}
    else:
        st.bad_epochs += 1
    rec = {
        "epoch": epoch + 1,
        "train_loss": train_loss,
        "val_px": val,
        "val_px_by_style": val_by,
        **({} if val_ink is None else {"val_ink_px": val_ink}),
        "lr": run.opt.param_groups[0]["lr"],
        "seconds": time.perf_counter() - t_ep,
    }
    st.history.append(rec)
    if run.ranks.main:
        atomic_torch_save(
            _checkpoint(run, epoch, st.prior_seconds + time.perf_counter() - t_start), run_dir / CHECKPOINT_NAME
        )
        with open(run_dir / "log.jsonl", "a") as fh:
            fh.write(json.dumps(rec) + "\n")
    return rec


def _say_epoch(run: _Run, rec: dict) -> None:
    st, cfg = run.state, run.cfg
    terms = {**rec["val_px_by_style"], **({"ink": rec["val_ink_px"]} if "val_ink_px" in rec else {})}
    per = " (" + ", ".join(f"{k} {v:.4f}" for k, v in terms.items()) + ")" if len(terms) > 1 else ""
    run.say(
        f"epoch {rec['epoch']}/{cfg.epochs}: loss {rec['train_loss']:.5f}, val {rec['val_px']:.4f} px{per}, "
        f"best {st.best_val:.4f} px @ {st.best_epoch}, lr {rec['lr']:.2e}, {rec['seconds']:.1f} s/epoch"
    )


def _epochs(run: _Run, run_dir: Path, progress: bool, log_every: int) -> tuple[bool, float]:
    """The epochs from the start (or the checkpoint) to the end or an early stop; returns whether
    it stopped early and the training time, s."""
    from handwriting.progress import Progress

    cfg, st = run.cfg, run.state
    t_start = time.perf_counter()
    stopped_early = False
    with Progress(cfg.epochs, "train", enabled=None if progress else False) as bar:
        bar.update(st.start_epoch)
        for epoch in range(st.start_epoch, cfg.epochs):
            if st.bad_epochs >= cfg.patience:
                stopped_early = True
                break
            rec = _epoch(run, epoch, run_dir, t_start)
            bar.set_postfix(
                f"loss {rec['train_loss']:.4f} val {rec['val_px']:.4f} px best {st.best_val:.4f}@{st.best_epoch}"
            )
            bar.update(1)
            if log_every and ((epoch + 1) % log_every == 0 or epoch + 1 == cfg.epochs):
                _say_epoch(run, rec)
        else:
            stopped_early = st.bad_epochs >= cfg.patience and len(st.history) < cfg.epochs
    return stopped_early, st.prior_seconds + time.perf_counter() - t_start


# ------------------------------------------------------------------------------------ the model


def _model_info(run: _Run, seconds: float, stopped_early: bool) -> dict:
    """The model file's record of the run: settings, data, pre-training, figures."""
    cfg, st, data, ink = run.cfg, run.state, run.data, run.ink
    best_rec = next((h for h in st.history if h["epoch"] == st.best_epoch), {})
    best_by = best_rec.get("val_px_by_style", {})
    epoch_times = [h["seconds"] for h in st.history]
    training = {
        "config": cfg.to_dict(),
        "epochs_run": len(st.history),
        "best_epoch": st.best_epoch,
        "stopped_early": bool(stopped_early),
        "seconds": round(seconds, 1),
        "median_epoch_seconds": round(float(np.median(epoch_times)), 3) if epoch_times else None,
        "torch_threads": torch.get_num_threads(),
        **({"data_parallel_ranks": run.ranks.world} if run.ranks.world > 1 else {}),
    }
    info = {
        "training": training,
        "data": {
            "sources": data.description,
            "n_train": int(len(data.train_idx)),
            "n_val": int(len(data.val_idx)),
            "split": f"70/15/15, seed {cfg.split_seed} (test part unused)",
            "augment": list(cfg.augment),
            **({} if ink is None else {"ink": ink.description}),
        },
        "pretraining": run.pre_info,
        "metrics": {
            "val_mean_point_distance_px": round(st.best_val, 5),
            "val_distance": "paths resampled by arc length" if cfg.loss == "path" else "equal-time points",
            "val_mean_point_distance_px_by_style": {k: round(v, 5) for k, v in best_by.items()},
            "early_stopping": (
                "unweighted mean of the styles' validation mean point distances"
                if len(best_by) > 1
                else "validation mean point distance"
            )
            + (" and the ink distance on held-out MNIST test images" if ink is not None else ""),
            **({} if ink is None else {"val_ink_px": round(float(best_rec.get("val_ink_px", math.nan)), 5)}),
        },
        "n_parameters": count_parameters(run.net),
    }
    if run.styles:
        info["styles"] = {
            "codes": run.styles,
            "default": run.default_style,
            "augment_styles": list(cfg.augment_styles) if cfg.augment_styles is not None else list(run.styles),
        }
    return info


def _best_model(run: _Run, seconds: float, stopped_early: bool) -> TrainResult:
    st, net = run.state, run.net
    net.to("cpu")
    net.load_state_dict(st.best_state)
    for p in net.parameters():
        p.requires_grad_(False)
    info = _model_info(run, seconds, stopped_early)
    model = HandwritingModel(
        net, run.cfg.arch, run.arch_kwargs, run.scaler, dmpmod.DEFAULT, info, run.styles, run.default_style
    )
    return TrainResult(model, st.history, st.best_epoch, st.best_val, seconds, stopped_early)


def train(
    cfg: TrainConfig,
    *,
    run_dir: Path | str,
    resume: bool = False,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
    log_every: int = 10,
    ranks: Ranks | None = None,
) -> TrainResult:
    """Train a network as ``cfg`` says; checkpoints go to ``run_dir``.

    Parameters
    ----------
    cfg : TrainConfig
    run_dir : path
        Folder of ``checkpoint.pt`` (written after every epoch), ``classifier.pt`` and
        ``log.jsonl`` (one line of metrics per epoch).
    resume : bool
        Continue from ``run_dir/checkpoint.pt`` (its settings must match ``cfg``; ``epochs``
        and ``patience`` may differ).
    progress : bool
        A progress bar on stderr when it is a terminal.
    log : callable(str), optional
        Receives status lines (default: print to stderr).
    log_every : int
        Epochs between status lines.
    ranks : Ranks, optional
        This process's place in a data-parallel run (default: from torchrun's environment,
        :meth:`Ranks.from_env`; a plain run outside torchrun). Only rank 0 writes files and
        status lines.

    Raises
    ------
    DatasetError, ModelError
        Bad data, a missing or incompatible checkpoint.

    Notes
    -----
    Sets glibc's malloc thresholds for the whole process (:func:`keep_freed_memory`, from
    ``_setup``); they stay after training: memory freed later is kept in the heap too (up to
    1 GiB). Only speed changes, never a result.
    """
    ranks = ranks or Ranks.from_env()
    say = log or (lambda s: print(s, file=sys.stderr, flush=True))
    if not ranks.main:
        say, progress = (lambda s: None), False
    run_dir = Path(run_dir)
    ckpt = read_checkpoint(run_dir / CHECKPOINT_NAME, cfg) if resume else None
    if ranks.main:
        run_dir.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(max(1, int(cfg.threads)))
    torch.manual_seed(cfg.seed)
    run = _setup(cfg, run_dir, ckpt, ranks, progress, say)
    say(_describe(run))
    stopped_early, seconds = _epochs(run, run_dir, progress, log_every)
    return _best_model(run, seconds, stopped_early)
