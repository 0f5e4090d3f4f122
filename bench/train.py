"""Benchmark: training cost of the image-to-DMP networks on this machine.

Prints, for IMEDNet, CIMEDNet with max-pooling (without and with a 2-style code, as shipped)
and the authors' unpooled CIMEDNet:
  * the parameter count and model file size (float32);
  * the median time of one training step (forward, loss, backward, AdamW step) over
    ``--steps`` steps after 3 warm-up steps, for the parameter loss and the trajectory loss
    (differentiable DMP roll-out), and the implied time per epoch on 14,000 samples
    (the paper's 70 % of 20,000);
  * for the shipped network (2 styles), the same for the ``path`` loss and for the ``path`` loss
    with the ink loss (``--ink-batch`` real images per step beside the batch, ``--ink-points``
    medial-axis points each, as ``handwrite train --ink-mnist`` does);
  * the median time of a real epoch through :func:`handwriting.training.train` on generated
    data, for the pooled CIMEDNet (``--real-epochs``; includes shuffling, validation and the
    checkpoint written after every epoch).

With ``--recipe``: seconds per epoch of the shipped recipe's last run (run 4 of docs/results.md
"## Commands", ``--init`` the shipped model, one thread), on its data cut by ``--scale``: the CPU
time of ``--steps`` real training steps (``handwriting.training.loop._step``: batch, augmentation,
128 + 64 images forward, path and ink losses, backward, AdamW) and of a validation, scaled to the
recipe's 438 steps (56,000 samples) and 12,000 + 1,000 validation images. ``--baseline REV``
runs the same, alternately, with the tree at git revision REV (``git archive``) and prints the
ratio; ``--same-result REV`` trains ``--check-steps`` steps of the recipe in both trees from the
same seed and prints the largest relative differences of the losses and weights, beside those of
the baseline run with 2 threads against 1 (what float rounding alone does to them);
``--default-malloc`` adds this tree without the training loop's malloc thresholds
(``loop.keep_freed_memory``) to the alternation. Before the recipe, the parts of a step that
changed, old way and new way alternately (:func:`parts`).

Usage: ``python bench/train.py [--threads 2] [--batch-size 128] [--steps 15] [--real-epochs 2]``,
``python bench/train.py --recipe [--baseline REV] [--pairs 3] [--same-result REV] [--default-malloc]``
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

import handwriting
from handwriting.models import ParamScaler, build_network, count_parameters
from handwriting.training import GenSpec, TrainConfig, train
from handwriting.training.losses import _batch_loss, _InkBatch
from handwriting.training.network import make_optimizer

N_EPOCH = 14_000
REPO = Path(__file__).resolve().parents[1]
RECIPE_TRAIN, RECIPE_VAL = 56_000, 12_000  # run 4's 80,000 samples split 70/15/15
RUN4 = [  # docs/results.md "## Commands", run 4, but for --out, --run-dir, --init, --ink-mnist and --threads
    *("--gen", "per_digit=2000,seed=500"),
    *("--gen", "per_digit=1000,seed=501,width=1.5,width_jitter=0.5,sigma=0.5"),
    *("--gen", "per_digit=1000,seed=502,width=2.0,width_jitter=0.7,sigma=0.8,antialias=true"),
    *("--gen", "variant=human,per_digit=4000,seed=11,augment=0.3,workers=2"),
    *("--augment", "stroke,saltpepper,contrast,blur,awgn", "--augment-styles", "paper", "--loss", "path"),
    *("--ink-count", "20000", "--ink-weight", "1.0", "--ink-batch", "64"),
    *("--lr", "2e-4", "--warmup-epochs", "1", "--epochs", "40", "--patience", "15"),
]


def step_times(
    arch: str,
    kwargs: dict,
    loss: str,
    batch: int,
    steps: int,
    rng: np.random.Generator,
    ink_batch: int = 0,
    ink_points: int = 256,
) -> list[float]:
    """Wall seconds of each of ``steps`` training steps (after 3) of a fresh ``arch`` network on
    random ``batch`` images and targets, with ``ink_batch`` random ink images beside when > 0."""
    torch.manual_seed(0)
    net = build_network(arch, **kwargs)
    x = torch.from_numpy(rng.random((batch, 40, 40), dtype=np.float32))
    traj = torch.from_numpy((rng.random((batch, 301, 2)) * 40).astype(np.float32))
    target = torch.from_numpy((rng.random((batch, 54)) * 2 - 1).astype(np.float32))
    scaler = ParamScaler(np.full(54, -2000.0), np.full(54, 2000.0))
    cfg = TrainConfig(arch=arch, loss=loss)
    opt = make_optimizer(cfg, net)  # training's own (AdamW, the multi-tensor update)
    n_styles = int(kwargs.get("n_styles", 0))
    codes = torch.from_numpy(rng.integers(0, n_styles, batch)) if n_styles else None
    ink = None
    if ink_batch:
        ink = _InkBatch(
            torch.from_numpy(rng.random((ink_batch, 40, 40), dtype=np.float32)),
            torch.from_numpy((rng.random((ink_batch, ink_points, 2)) * 40).astype(np.float32)),
            torch.ones(ink_batch, ink_points, dtype=torch.bool),
            n_styles - 1 if n_styles else None,
        )
    out = []
    for i in range(steps + 3):
        t0 = time.perf_counter()
        lval = _batch_loss(net, scaler, cfg, x, codes, target, traj, ink=ink)
        opt.zero_grad(set_to_none=True)
        lval.backward()
        opt.step()
        if i >= 3:
            out.append(time.perf_counter() - t0)
    return out


# ------------------------------------------------------------------------------ the shipped recipe


def recipe_config(scale: int, ink_count: int, mnist: str) -> TrainConfig:
    """Run 4's settings through ``handwrite train``'s own parser, the generated sets cut to
    ``per_digit // scale``, ``ink_count`` real images, initialised from the shipped model, 1 thread."""
    from handwriting.training.cli import config_from_args, train_parser

    argv = [re.sub(r"per_digit=(\d+)", lambda m: f"per_digit={int(m[1]) // scale}", a) for a in RUN4]
    argv[argv.index("--ink-count") + 1] = str(ink_count)
    default = REPO / "handwriting" / "weights" / "default.pt"
    extra = ["--out", "unused.pt", "--init", str(default), "--ink-mnist", mnist, "--threads", "1"]
    return config_from_args(train_parser(argparse.ArgumentParser).parse_args(argv + extra))


def prepare_recipe(cfg: TrainConfig, path: Path) -> str:
    """Load (generate) the recipe's data once and pickle it with ``cfg`` for the workers."""
    from handwriting.training.data import load_training_data
    from handwriting.training.ink import load_ink_data

    data, ink = load_training_data(cfg), load_ink_data(cfg)
    with open(path, "wb") as fh:
        pickle.dump((cfg, data, ink), fh)
    return (
        f"{len(data.train_idx)} train / {len(data.val_idx)} val samples, {len(ink.images)} real images for the ink "
        f"loss (padded to {ink.points.shape[1]} medial-axis points), {len(ink.val_images)} validating it"
    )


def _recipe_run(cache: Path, tmp: Path, threads: int, default_malloc: bool = False):
    """The worker's run of the pickled recipe, set up by the loop's own ``_setup`` (this tree's or the
    baseline's, whichever ``handwriting`` is on the path); ``default_malloc``: without the loop's
    ``keep_freed_memory`` (glibc's own malloc thresholds, the old way)."""
    from handwriting.training import loop
    from handwriting.training.distributed import Ranks

    with open(cache, "rb") as fh:
        cfg, data, ink = pickle.load(fh)
    loop.load_training_data = lambda *a, **k: data
    loop.load_ink_data = lambda *a, **k: ink
    if default_malloc:
        loop.keep_freed_memory = lambda: False
    torch.set_num_threads(threads)
    torch.manual_seed(cfg.seed)
    return loop, loop._setup(cfg, tmp, None, Ranks(), False, lambda s: None)


def _batches(loop, run, steps: int):
    """The first ``steps`` global batches of the training loop, epoch after epoch, with the epoch's
    generator (as ``loop._train_epoch`` draws them)."""
    cfg, n, done, epoch = run.cfg, len(run.data.train_idx), 0, 0
    while done < steps:
        gen = torch.Generator().manual_seed(cfg.seed * 100003 + epoch)
        perm = torch.randperm(n, generator=gen)
        for i in range(0, n, cfg.batch_size):
            if done == steps:
                break
            yield perm[i : i + cfg.batch_size], gen
            done += 1
        epoch += 1


def worker(kind: str, cache: Path, steps: int, out: Path, threads: int) -> None:
    """:func:`_work` on the pickled recipe in a scratch run folder, ``threads`` torch threads
    (``kind`` ``time-default-malloc``: ``time`` with glibc's own malloc thresholds)."""
    with tempfile.TemporaryDirectory() as tmp:
        loop, run = _recipe_run(cache, Path(tmp), threads, default_malloc=kind == "time-default-malloc")
        _work(loop, run, kind, steps, out)


def _work(loop, run, kind: str, steps: int, out: Path) -> None:
    """``time``: CPU seconds of each of ``steps`` training steps (after 3) and of a validation,
    with and without the ink images; ``check``: the losses of ``steps`` steps and the weights after."""
    run.model.train()
    if kind == "check":
        losses = [loop._step(run, idx, gen) for idx, gen in _batches(loop, run, steps)]
        state = {k: v.numpy() for k, v in run.net.state_dict().items()}
        np.savez(out, losses=np.array(losses), val=np.array(loop._validate_epoch(run)[0]), **state)
        return
    times = []
    for i, (idx, gen) in enumerate(_batches(loop, run, steps + 3)):
        c0 = time.process_time()
        loop._step(run, idx, gen)
        if i >= 3:
            times.append(time.process_time() - c0)
    c0 = time.process_time()
    loop._validate_epoch(run)
    val = time.process_time() - c0
    run.ink_t = None
    c0 = time.process_time()
    loop._validate_epoch(run)
    val_path = time.process_time() - c0
    rec = {"steps": times, "val_path": val_path, "val_ink": val - val_path, "n_val": len(run.data.val_idx)}
    out.write_text(json.dumps({**rec, "tree": str(Path(handwriting.__file__).parents[1])}))


def _epoch_seconds(rec: dict, batch: int) -> tuple[float, float]:
    """Median step CPU, s, and the recipe's epoch from it: its steps, its validation."""
    step = statistics.median(rec["steps"])
    n_steps = -(-RECIPE_TRAIN // batch)
    return step, n_steps * step + rec["val_path"] * RECIPE_VAL / rec["n_val"] + rec["val_ink"]


def _run_worker(tree: Path, kind: str, cache: Path, steps: int, out: Path, threads: int = 1) -> None:
    cmd = [
        sys.executable,
        str(Path(__file__).resolve()),
        "--worker",
        kind,
        str(cache),
        str(steps),
        str(out),
        str(threads),
    ]
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1")
    p = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"worker in {tree} failed ({p.returncode}): {p.stderr.strip()[-800:]}")


def _differences(old: dict, new: dict) -> str:
    """The largest relative differences of two check runs' step losses and weights."""
    lo, ln = old["losses"], new["losses"]
    rel = np.abs(ln - lo) / np.abs(lo)
    w_rel = {
        k: float(np.abs(new[k] - v).max() / max(np.abs(v).max(), 1e-30))
        for k, v in old.items()
        if k not in ("losses", "val")
    }
    worst = max(w_rel, key=w_rel.__getitem__)
    return (
        f"first step's loss {'equal bit for bit' if lo[0] == ln[0] else f'{rel[0]:.1e} apart'}, the first 10 steps' "
        f"losses to {rel[:10].max():.1e}, all {len(rel)} to {rel.max():.1e} (median {np.median(rel):.1e}); the weights "
        f"to {w_rel[worst]:.1e} ({worst}; max |difference| / max |weight| of each tensor); the validation figure "
        f"{float(old['val']):.6f} and {float(new['val']):.6f} px"
    )


def same_result(old_tree: Path, cache: Path, steps: int, tmp: Path) -> None:
    """The recipe trained ``steps`` steps from the same seed in the baseline and in this tree, one
    thread, and, for the size of float rounding's effect, the baseline with two threads."""
    runs = []
    for tree, threads in ((old_tree, 1), (REPO, 1), (old_tree, 2)):
        out = tmp / f"check-{len(runs)}.npz"
        _run_worker(tree, "check", cache, steps, out, threads)
        runs.append(dict(np.load(out)))
    losses = runs[0]["losses"]
    print(f"same result, {steps} steps of the recipe from seed 0 (losses {losses[0]:.6f} -> {losses[-1]:.6f}):")
    print(f"  this tree against the baseline: {_differences(runs[0], runs[1])}")
    print(f"  control, the baseline with 2 threads against 1: {_differences(runs[0], runs[2])}")


def _alternating(fns: dict, repeats: int) -> dict[str, float]:
    """Median CPU seconds of each function, called in turn ``repeats`` times (after one call each)."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    for i in range(repeats + 1):
        for k, fn in fns.items():
            c0 = time.process_time()
            fn()
            if i:
                times[k].append(time.process_time() - c0)
    return {k: statistics.median(v) for k, v in times.items()}


def parts(repeats: int) -> None:
    """The step's parts that changed, old way and new way alternately (one thread, CPU time):
    the ink term (64 roll-outs against 64 x 256 padded medial-axis points), the CIMEDNet's two
    max-poolings and its first convolution, and the stroke augmentation's 3 x 3 filter; and, for their share of a step, the
    roll-out (unchanged) and the whole augmentation of a batch (new way)."""
    from torch import nn

    from handwriting import dmp as dmpmod
    from handwriting.models import _FirstConv, _MaxPool2
    from handwriting.training import augment_batch
    from handwriting.training.augment import _max3x3
    from handwriting.training.losses import ink_distance

    torch.set_num_threads(1)
    g = torch.Generator().manual_seed(0)
    paths = torch.cumsum(torch.randn(64, 301, 2, generator=g) * 0.3, 1) + 20
    pts = torch.rand(64, 256, 2, generator=g) * 30 + 5
    mask = torch.arange(256)[None] < torch.randint(60, 220, (64, 1), generator=g)

    def ink(dense: bool):
        return lambda: ink_distance(paths.clone().requires_grad_(True), pts, mask, dense=dense).mean().backward()

    def pool(fn, shape):
        x = torch.randn(*shape, generator=g, requires_grad=True)
        return lambda: fn(x).sum().backward()

    def conv(fn):
        x, w, b = (
            torch.rand(192, 1, 40, 40, generator=g),
            torch.randn(10, 1, 5, 5, requires_grad=True),
            torch.zeros(10, requires_grad=True),
        )
        return lambda: fn(x, w, b).sum().backward()

    native2 = lambda t: nn.functional.max_pool2d(t, 2)  # noqa: E731
    img = torch.rand(64, 1, 40, 40, generator=g)
    batch = torch.rand(128, 40, 40, generator=g)
    params = torch.randn(64, 55, generator=g, dtype=torch.float32, requires_grad=True)
    cases = {
        "ink term fwd+bwd": (ink(True), ink(False)),
        "max-pool 192x10x36x36 fwd+bwd": (pool(native2, (192, 10, 36, 36)), pool(_MaxPool2.apply, (192, 10, 36, 36))),
        "max-pool 192x20x14x14 fwd+bwd": (pool(native2, (192, 20, 14, 14)), pool(_MaxPool2.apply, (192, 20, 14, 14))),
        "first conv 192 images fwd+bwd": (conv(lambda x, w, b: nn.functional.conv2d(x, w, b)), conv(_FirstConv.apply)),
        "3x3 filter 64x40x40, twice": (
            lambda: (nn.functional.max_pool2d(img, 3, 1, 1), -nn.functional.max_pool2d(-img, 3, 1, 1)),
            lambda: (_max3x3(img), -_max3x3(-img)),
        ),
    }
    from bench.timing import load_average

    print(f"the parts, old way / new way alternately, {repeats} times, 1 thread, CPU ms; {load_average()}")
    for name, (old, new) in cases.items():
        m = _alternating({"old": old, "new": new}, repeats)
        print(f"  {name:32s} old {m['old'] * 1e3:7.2f}  new {m['new'] * 1e3:7.2f}  ratio {m['old'] / m['new']:5.2f}x")
    kinds = ["stroke", "saltpepper", "contrast", "blur", "awgn"]
    same = _alternating(
        {
            "roll-out 64 fwd+bwd": lambda: dmpmod.rollout_torch(params).sum().backward(),
            "augmentation, 128 images": lambda: augment_batch(batch, kinds, torch.Generator().manual_seed(1)),
        },
        repeats,
    )
    print("  for their share: " + ", ".join(f"{k} {v * 1e3:.2f}" for k, v in same.items()))


def recipe(args: argparse.Namespace) -> None:
    """Seconds per epoch of the shipped recipe's last run, this tree and (alternately) the baseline."""
    cfg = recipe_config(args.scale, args.ink_count, args.mnist)
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        cache = tmp / "recipe.pkl"
        print(f"shipped recipe (run 4), data / {args.scale}: {prepare_recipe(cfg, cache)}")
        revs = dict.fromkeys(r for r in (args.baseline, args.same_result) if r)
        from bench.timing import baseline_tree

        old = {rev: baseline_tree(rev, tmp / f"rev{i}" / "baseline") for i, rev in enumerate(revs)}
        if args.same_result:
            same_result(old[args.same_result], cache, args.check_steps, tmp)
        trees = {f"baseline {args.baseline}": (old[args.baseline], "time")} if args.baseline else {}
        trees["this tree"] = (REPO, "time")
        if args.default_malloc:
            trees["this tree, glibc malloc"] = (REPO, "time-default-malloc")
        if args.pairs > 0:
            _time_trees(trees, cache, args, cfg.batch_size)


def _time_trees(trees: dict[str, tuple[Path, str]], cache: Path, args: argparse.Namespace, batch: int) -> None:
    """``args.pairs`` timing workers per tree (and worker kind), alternating: step, validation, epoch,
    and the first one's ratio to each other's (of the medians, and the median of the rounds')."""
    from bench.timing import load_average

    tmp = cache.parent
    print(f"{args.pairs} x {args.steps} steps per tree, alternating, 1 thread, CPU time; {load_average()}")
    res: dict[str, list[dict]] = {k: [] for k in trees}
    for i in range(args.pairs):
        for name, (tree, kind) in trees.items():
            out = tmp / f"time-{i}-{name.replace(' ', '_').replace(',', '')}.json"
            _run_worker(tree, kind, cache, args.steps, out)
            rec = json.loads(out.read_text())
            if Path(rec["tree"]) != tree.resolve():
                raise SystemExit(f"{name}: the worker imported handwriting from {rec['tree']}, not {tree}")
            res[name].append(rec)
    epochs, rounds = {}, {}
    for name, recs in res.items():
        per = rounds[name] = [_epoch_seconds(r, batch) for r in recs]
        step, epoch = statistics.median(p[0] for p in per), statistics.median(p[1] for p in per)
        epochs[name] = (step, epoch)
        vp = statistics.median(r["val_path"] * RECIPE_VAL / r["n_val"] for r in recs)
        vi = statistics.median(r["val_ink"] for r in recs)
        print(
            f"  {name:24s} step {step * 1e3:6.1f} ms (runs {', '.join(f'{p[0] * 1e3:.1f}' for p in per)}), "
            f"validation {vp:.1f} s + ink {vi:.1f} s: {epoch:6.1f} s per epoch"
        )
    first, *others = epochs
    for name in others:
        (so, eo), (sn, en) = epochs[first], epochs[name]
        per_round = [a[1] / b[1] for a, b in zip(rounds[first], rounds[name])]
        print(
            f"  ratio {first} / {name}: step {so / sn:.2f}x, epoch {eo / en:.2f}x (rounds "
            f"{', '.join(f'{r:.2f}' for r in per_round)}: median {statistics.median(per_round):.2f}x)"
        )
    print(f"  {load_average()}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--batch-size", type=int, default=128)
    ap.add_argument("--steps", type=int, default=15)
    ap.add_argument("--real-epochs", type=int, default=2, help="epochs of a real train() run (0: skip)")
    ap.add_argument("--skip-unpooled", action="store_true")
    ap.add_argument("--ink-batch", type=int, default=64)
    ap.add_argument("--ink-points", type=int, default=256)
    ap.add_argument("--recipe", action="store_true", help="seconds per epoch of the shipped recipe's last run")
    ap.add_argument("--scale", type=int, default=20, help="--recipe: per_digit of its generated sets / SCALE")
    ap.add_argument("--ink-count", type=int, default=20000, help="--recipe: real images for the ink loss")
    ap.add_argument("--mnist", default=str(REPO.parent / "shared" / "data" / "mnist"), help="--recipe: MNIST folder")
    ap.add_argument("--pairs", type=int, default=3, help="--recipe: runs per tree, alternating")
    ap.add_argument("--baseline", default=None, metavar="REV", help="--recipe: also the tree at git revision REV")
    ap.add_argument("--same-result", default=None, metavar="REV", help="--recipe: train both trees, compare")
    ap.add_argument("--check-steps", type=int, default=300, help="--same-result: training steps")
    ap.add_argument(
        "--default-malloc", action="store_true", help="--recipe: also this tree with glibc's own malloc thresholds"
    )
    ap.add_argument("--part-repeats", type=int, default=15, help="--recipe: calls of each changed part")
    ap.add_argument("--worker", nargs=5, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if (args.baseline or args.same_result or args.default_malloc) and not args.recipe:
        ap.error("--baseline, --same-result and --default-malloc go with --recipe")
    if args.worker:
        kind, cache, steps, out, threads = args.worker
        return worker(kind, Path(cache), int(steps), Path(out), int(threads))
    # bench.timing only here, in the main process: a worker runs with a baseline tree first on its
    # path, whose bench/ may lack what this tree's has
    sys.path.insert(0, str(REPO))
    if args.recipe:
        parts(args.part_repeats)
        return recipe(args)
    networks(args)


def networks(args: argparse.Namespace) -> None:
    """Step times of each network and loss, the implied epoch, and ``--real-epochs`` of train()."""
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    print(
        f"torch {torch.__version__}, {args.threads} threads, {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} CPUs; batch {args.batch_size}; epoch = {N_EPOCH} samples"
    )
    variants = [
        ("IMEDNet", "imednet", {}),
        ("CIMEDNet pooled", "cimednet", {"pooling": True}),
        ("CIMEDNet pooled, 2 styles", "cimednet", {"pooling": True, "n_styles": 2}),
    ]
    if not args.skip_unpooled:
        variants.append(("CIMEDNet unpooled (authors)", "cimednet", {"pooling": False}))
    print(f"{'network':<28}{'parameters':>12}{'file MiB':>10}{'loss':>12}{'step ms':>10}{'s / epoch':>11}")
    for name, arch, kw in variants:
        n = count_parameters(build_network(arch, **kw))
        for loss in ("params", "trajectory"):
            ts = step_times(arch, kw, loss, args.batch_size, args.steps, rng)
            med = statistics.median(ts)
            print(
                f"{name:<28}{n:>12,}{n * 4 / 2**20:>10.1f}{loss:>12}{med * 1e3:>10.1f}{med * N_EPOCH / args.batch_size:>11.1f}"
            )
    kw = {"pooling": True, "n_styles": 2}
    n = count_parameters(build_network("cimednet", **kw))
    for label, ink in (("path", 0), ("path + ink", args.ink_batch)):
        med = statistics.median(
            step_times("cimednet", kw, "path", args.batch_size, args.steps, rng, ink, args.ink_points)
        )
        print(
            f"{'CIMEDNet pooled, 2 styles':<28}{n:>12,}{n * 4 / 2**20:>10.1f}{label:>12}{med * 1e3:>10.1f}"
            f"{med * N_EPOCH / args.batch_size:>11.1f}"
        )
    if args.real_epochs > 0:
        with tempfile.TemporaryDirectory() as tmp:
            cfg = TrainConfig(
                arch="cimednet",
                gen=[GenSpec(per_digit=2000, seed=0)],
                pretrain="none",
                epochs=args.real_epochs,
                batch_size=args.batch_size,
                threads=args.threads,
            )
            t0 = time.perf_counter()
            res = train(cfg, run_dir=tmp, progress=False, log=lambda s: None)
            total = time.perf_counter() - t0
        ep = [h["seconds"] for h in res.history]
        print(
            f"real train() epochs, CIMEDNet pooled, trajectory loss, 14,000 + 3,000 val samples: median "
            f"{statistics.median(ep):.1f} s / epoch over {len(ep)} (call incl. data generation {total:.0f} s)"
        )


if __name__ == "__main__":
    main()
