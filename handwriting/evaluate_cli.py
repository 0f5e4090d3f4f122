"""``handwrite evaluate``: the command line of :mod:`handwriting.evaluate` (its options, the run over
the test sets and the real digits, the text or JSON it prints, ``--record`` into the model file).
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from handwriting import argtypes
from handwriting.errors import DatasetError, OutputError
from handwriting.evaluate import (
    DEFAULT_EVAL_SEED,
    HUMAN_SET,
    REAL_MODE_GROUPS,
    REAL_MODES,
    TEST_SETS,
    VARIANTS,
    SetResult,
    draw_examples,
    evaluate_model,
    evaluate_real,
    evaluate_real_traced,
    format_table,
    real_set_name,
    results_json,
)
from handwriting.outpaths import check_output_file

if TYPE_CHECKING:  # pragma: no cover
    from handwriting.models import HandwritingModel

__all__ = ["cli_evaluate", "evaluate_parser", "record_results", "training_seeds"]


def _sets_arg(text: str) -> list[str]:
    import argparse

    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise argparse.ArgumentTypeError(
            f"expected a comma-separated list of test sets, got {text!r} (choose from {', '.join(TEST_SETS)})"
        )
    bad = [n for n in names if n not in TEST_SETS]
    if bad:
        raise argparse.ArgumentTypeError(
            f"unknown test set{'s' if len(bad) > 1 else ''} {', '.join(map(repr, bad))} "
            f"(choose from {', '.join(TEST_SETS)})"
        )
    return names


def evaluate_parser(parser_cls: type) -> Any:
    p = parser_cls(
        prog="handwrite evaluate",
        description="Measure a model with the paper's DTW measure on the five test sets, generated fresh "
        "from a seed (Table 1), optionally on real hand-traced digits.",
    )
    p.add_argument("--model", type=Path, default=None, help="model file (default: the shipped model)")
    p.add_argument(
        "--per-digit", type=argtypes.positive_int, default=300, help="test samples per digit and set (default 300)"
    )
    p.add_argument(
        "--seed",
        type=argtypes.seed,
        default=DEFAULT_EVAL_SEED,
        help=f"seed of the test sets (default {DEFAULT_EVAL_SEED})",
    )
    p.add_argument(
        "--sets",
        type=_sets_arg,
        default=list(VARIANTS),
        help=f"comma-separated test sets (default the paper's five; also {HUMAN_SET!r}: synthetic digits "
        "drawn the way people write, in the model's human style)",
    )
    p.add_argument("--real", type=Path, default=None, help="also measure on a hand-traced digit file (.npz)")
    p.add_argument(
        "--real-mode",
        choices=(*REAL_MODE_GROUPS, *REAL_MODES),
        default="trace",
        help="trace (default): through handwriting.trace, the product's image-to-path step, with and "
        "without shape refinement (rows 'handtraced-trace', 'handtraced-trace-norefine'); preprocess: "
        "the network on handwriting.preprocess's input (row 'handtraced'); pad: on the zero-padded "
        "image (row 'handtraced-pad'); both: preprocess and pad; all: every row",
    )
    p.add_argument(
        "--style",
        default=None,
        help="style code for every row (default: 'paper' on the five sets, 'human' on the human set, the "
        "model's default style ('human' for the shipped model) on --real; a model without styles takes none)",
    )
    p.add_argument(
        "--refine",
        action="store_true",
        help="refine the DMPs of the --sets rows on their images' ink too, as handwriting.trace does "
        "(the --real trace rows say themselves whether they are refined)",
    )
    p.add_argument(
        "--figure", type=Path, default=None, help="write example predictions as a PNG (like the paper's Fig. 3)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--record",
        action="store_true",
        help="store the results in the model file's metrics (rewritten atomically; weights unchanged)",
    )
    p.add_argument("--threads", type=argtypes.positive_int, default=None, help="torch threads (default min(2, CPUs))")
    p.add_argument("--debug", action="store_true")
    return p


def training_seeds(model: HandwritingModel, variant: str = "s-mnist") -> set[int]:
    """Seeds of the ``variant`` data a model was trained on, from its file's description."""
    out: set[int] = set()
    for src in (model.info.get("data") or {}).get("sources", []):
        if src.get("variant", src.get("generated")) == variant and src.get("seed") is not None:
            out.add(int(src["seed"]))
    return out


def record_results(
    model: HandwritingModel,
    path: Path | str | None,
    results: dict[str, SetResult],
    *,
    per_digit: int,
    seed: int,
) -> Path:
    """Store ``results`` under ``info["metrics"]["evaluation"]`` of the model file at ``path``
    (None: the shipped file) and rewrite it atomically. Each row keeps its mean, std, n, style,
    per-digit means and (real handwriting) mode."""
    from handwriting.models import default_model_path, save_model

    target = Path(path) if path is not None else default_model_path()
    metrics = dict(model.info.get("metrics") or {})
    ev = {name: r.to_dict(paper=False) for name, r in results.items()}
    metrics["evaluation"] = {
        "measure": "paper's DTW: accumulated cost / (N + M), px",
        "test_sets": f"handwrite evaluate: make_dataset(variant, per_digit={per_digit}, seed={seed})",
        "real_modes": [r.mode for r in results.values() if r.mode is not None],
        "results": ev,
    }
    model.info = {**model.info, "metrics": metrics}
    return save_model(model, target)


def _check_png_target(path: Path) -> None:
    if path.suffix.lower() != ".png":
        raise OutputError(
            f"figure path {str(path)!r}: the figure is a PNG, so its name must end in .png "
            f"(got {path.suffix or 'no suffix'!r})"
        )
    check_output_file(path, "figure path", parent_must_exist=True)


def _measure(args: Any, model: HandwritingModel, modes: list[str]) -> dict[str, SetResult]:
    """Every row the options ask for: the ``--sets`` rows, then the ``--real`` rows, with a
    progress bar."""
    from handwriting.progress import Progress

    results: dict[str, SetResult] = {}
    with Progress(len(args.sets) + (len(modes) if args.real is not None else 0), "evaluate") as bar:
        for v in args.sets:
            bar.set_postfix(v)
            results.update(
                evaluate_model(
                    model, variants=[v], per_digit=args.per_digit, seed=args.seed, style=args.style, refine=args.refine
                )
            )
            bar.update(1)
        if args.real is not None:
            pair = {"trace", "trace-norefine"} <= set(modes)  # both rows from one pass of the product
            for mode in modes:
                bar.set_postfix(real_set_name(mode))
                if pair and mode in ("trace", "trace-norefine"):
                    if real_set_name(mode) not in results:
                        results.update(evaluate_real_traced(model, args.real, style=args.style))
                else:
                    results[real_set_name(mode)] = evaluate_real(model, args.real, mode=mode, style=args.style)
                bar.update(1)
    return results


def _print_text(args: Any, model: HandwritingModel, results: dict[str, SetResult], seconds: float) -> None:
    """The plain-text report: the model, Table 1 beside the paper's, the real-handwriting rows."""
    src = args.model if args.model is not None else "shipped model"
    styles = f", styles {', '.join(model.styles)} (default {model.default_style})" if model.styles else ""
    print(
        f"model: {src} ({model.arch}, {model.n_parameters} parameters{styles}); test sets: {args.per_digit} per digit, seed {args.seed}"
    )
    print("paper's DTW measure (accumulated cost / (N + M)), pixels")
    print(format_table(results))
    for r in results.values():
        if r.mode is None:
            continue
        per = ", ".join(f"{k}: {x:.2f}" for k, x in r.per_digit.items())
        style = f", style {r.style}" if r.style is not None else ""
        print(
            f"real handwriting ({r.mode}{style}{', refined' if r.refined else ''}, MNIST px): "
            f"{r.mean:.3f} +- {r.std:.3f}; per digit {per}"
        )
    print(f"evaluated in {seconds:.1f} s" + (f"; figure {args.figure}" if args.figure is not None else ""))


def cli_evaluate(argv: Sequence[str], parser_cls: type) -> int:
    """``handwrite evaluate``: returns the exit status (errors raise typed exceptions)."""
    args = evaluate_parser(parser_cls).parse_args(list(argv))
    if args.figure is not None:
        _check_png_target(args.figure)
    if args.real is not None and not args.real.is_file():
        raise DatasetError(f"traced-digit file {str(args.real)!r} does not exist")
    import torch

    torch.set_num_threads(args.threads or max(1, min(2, os.cpu_count() or 1)))
    from handwriting.models import load_model

    model = load_model(args.model)
    if args.style is not None:
        model.style_index(args.style)  # an unknown style fails before any work
    modes = list(REAL_MODE_GROUPS.get(args.real_mode, (args.real_mode,)))
    for v in ("s-mnist", HUMAN_SET):
        if v in args.sets and args.seed in training_seeds(model, v):
            print(
                f"handwrite: warning: seed {args.seed} also generated this model's training digits; "
                f"the {v} test set then repeats training samples",
                file=sys.stderr,
            )
    t0 = time.perf_counter()
    results = _measure(args, model, modes)
    seconds = time.perf_counter() - t0
    if args.record:
        record_results(model, args.model, results, per_digit=args.per_digit, seed=args.seed)
    if args.figure is not None:
        draw_examples(
            model, args.figure, variants=args.sets, seed=args.seed, real=args.real, real_mode=modes[0], style=args.style
        )
    if args.json:
        print(json.dumps(results_json(results), indent=2))
    else:
        _print_text(args, model, results, seconds)
    return 0
