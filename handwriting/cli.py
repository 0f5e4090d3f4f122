"""The ``handwrite`` command: parses arguments, calls the pipeline or a subcommand, prints.

Exit status: 0 done; 2 bad input or usage; 3 a valid request that cannot be carried out;
1 an internal fault. Errors print exactly one line ``handwrite: error: ...`` on stderr
(with ``--debug`` a traceback follows it).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path

from handwriting import argtypes
from handwriting.errors import exit_status
from handwriting.variants import ALL_VARIANTS

SUBCOMMANDS = ("robots", "dataset", "train", "evaluate", "batch")


class UsageError(Exception):
    """Bad command-line usage (exit status 2)."""

    exit_code = 2


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors become one-line :class:`UsageError` s."""

    def error(self, message: str):  # noqa: D102 - argparse API
        raise UsageError(message)


# --------------------------------------------------------------------------------------------
# Parsers
# --------------------------------------------------------------------------------------------


def _main_parser() -> _Parser:
    p = _Parser(
        prog="handwrite",
        description="A robot arm writes the digit it sees. Subcommands: robots, dataset, train, evaluate, batch "
        "(`handwrite SUBCOMMAND --help`).",
    )
    p.add_argument("image", metavar="IMAGE", help="PNG/JPEG/BMP/TIFF of a handwritten digit or number")
    p.add_argument("--robot", default="iiwa", help="robot arm: iiwa, panda or ur5e (default iiwa)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default handwrite-out/<image stem>/)")
    p.add_argument("--model", type=Path, default=None, help="model file (default: the shipped model)")
    p.add_argument("--no-sim", action="store_true", help="stop after planning (no simulation, no recording)")
    p.add_argument("--no-record", action="store_true", help="simulate but write no recording.html")
    p.add_argument(
        "--rate", type=argtypes.positive_float, default=100.0, help="joints.csv sample rate in Hz (default 100)"
    )
    p.add_argument("--seed", type=argtypes.seed, default=0, help="seed for every random choice of the run (default 0)")
    p.add_argument(
        "--height-mm",
        type=argtypes.positive_float,
        default=None,
        help="height of a digit on the paper in mm (default: the robot's setting)",
    )
    p.add_argument(
        "--style",
        default=None,
        metavar="STYLE",
        help="pen convention of the model: human (how people write; the default) or paper (the paper's digits)",
    )
    p.add_argument(
        "--controller",
        choices=("real", "ideal"),
        default="real",
        help="the simulated arm's controller: real (its real interface, gains and rate; default) "
        "or ideal (exact inverse dynamics, for comparison)",
    )
    p.add_argument(
        "--no-refine",
        action="store_true",
        help="write the network's path as predicted (default: refined so that it lies on the ink)",
    )
    p.add_argument(
        "--no-jerk-limit",
        action="store_true",
        help="TOPP-RA's jerk-free plan, for comparison (default: the joint jerk is limited too, "
        "zero acceleration at the start and the end)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="write the picture even if it holds no digit (noise, shapes, a doodle, a letter)",
    )
    p.add_argument("--debug", action="store_true", help="tracebacks and details on errors")
    return p


def _robots_parser() -> _Parser:
    p = _Parser(prog="handwrite robots", description="List the robot arms and their joint limits.")
    p.add_argument("--json", action="store_true", help="print one JSON object keyed by robot name")
    p.add_argument("--debug", action="store_true")
    return p


def _dataset_parser() -> _Parser:
    p = _Parser(prog="handwrite dataset", description="Generate a synthetic digit dataset (.npz).")
    p.add_argument(
        "--variant",
        required=True,
        choices=ALL_VARIANTS,
        help="which set: the paper's five, or human (human-style digits, MNIST look, preprocessed)",
    )
    p.add_argument("--per-digit", type=argtypes.positive_int, required=True, help="samples per digit 0-9")
    p.add_argument("--seed", type=argtypes.seed, required=True, help="random seed (same seed, same file)")
    p.add_argument("--out", type=Path, required=True, help="output .npz file")
    p.add_argument("--preview", type=Path, default=None, help="also write a PNG grid of images and paths")
    p.add_argument("--debug", action="store_true")
    return p


# --------------------------------------------------------------------------------------------
# Commands
# --------------------------------------------------------------------------------------------


def _cmd_robots(argv: Sequence[str]) -> int:
    args = _robots_parser().parse_args(argv)
    from robots.registry import get_robot, robot_names

    specs = {name: get_robot(name) for name in robot_names()}
    if args.json:
        print(json.dumps({name: spec.summary_dict() for name, spec in specs.items()}, indent=2))
        return 0
    for spec in specs.values():
        print(spec.summary_text())
    return 0


def _cmd_dataset(argv: Sequence[str]) -> int:
    args = _dataset_parser().parse_args(argv)
    from handwriting.datasets import make_dataset, preview_format, save_dataset_with_preview
    from handwriting.outpaths import check_output_file

    check_output_file(args.out)
    if args.preview is not None:
        check_output_file(args.preview)
        preview_format(args.preview)  # refuse an unsupported image type before the long work
    ds = make_dataset(args.variant, per_digit=args.per_digit, seed=args.seed, progress=True)
    save_dataset_with_preview(ds, args.out, args.preview)  # both files or neither
    msg = f"wrote {args.out} ({len(ds.labels)} samples, variant {args.variant}, seed {args.seed})"
    if args.preview is not None:
        msg += f"; preview {args.preview}"
    print(msg)
    return 0


def _cmd_train(argv: Sequence[str]) -> int:
    from handwriting.training.cli import cli_train

    return cli_train(argv, _Parser)


def _cmd_batch(argv: Sequence[str]) -> int:
    from handwriting.batch import cli_batch  # imports Ray only when there is work for it

    return cli_batch(argv, _Parser)


def _cmd_evaluate(argv: Sequence[str]) -> int:
    from handwriting.evaluate_cli import cli_evaluate

    return cli_evaluate(argv, _Parser)


def _cmd_main(argv: Sequence[str]) -> int:
    args = _main_parser().parse_args(argv)
    from handwriting.pipeline import RunConfig, run

    cfg = RunConfig(
        image=Path(args.image),
        robot=args.robot,
        out=args.out,
        model=args.model,
        simulate=not args.no_sim,
        record=not (args.no_record or args.no_sim),
        rate_hz=args.rate,
        seed=args.seed,
        height_mm=args.height_mm,
        style=args.style,
        refine=not args.no_refine,
        jerk_limit=not args.no_jerk_limit,
        controller=args.controller,
        verbose=True,
        force=args.force,
    )
    result = run(cfg)
    print(result.summary())
    return 0


COMMANDS = {
    "robots": _cmd_robots,
    "dataset": _cmd_dataset,
    "train": _cmd_train,
    "evaluate": _cmd_evaluate,
    "batch": _cmd_batch,
}


class Terminated(BaseException):
    """SIGTERM arrived (``docker stop``, ``timeout``, systemd): unwinds like KeyboardInterrupt,
    so every ``finally`` removes its temporary files; exit status 143 (128 + 15)."""


def _on_sigterm(signum, frame) -> None:  # noqa: ANN001 - signal handler API
    raise Terminated()


def _error_line(text: str) -> None:
    """Print the one error line, on a line of its own (after an unfinished progress line too)."""
    from handwriting import progress

    progress.fresh_line(sys.stderr)
    print(f"handwrite: error: {text}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``handwrite`` console script; returns the exit status."""
    import signal
    import threading

    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    old_term = None
    if threading.current_thread() is threading.main_thread():
        old_term = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        if argv and argv[0] in COMMANDS:
            return COMMANDS[argv[0]](argv[1:])
        return _cmd_main(argv)
    except KeyboardInterrupt:
        _error_line("interrupted (SIGINT)")
        return 130
    except Terminated:
        _error_line("terminated (SIGTERM)")
        return 143
    except BrokenPipeError:  # e.g. `handwrite robots --json | head`: the reader has gone
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except Exception as exc:  # noqa: BLE001 - the one place where every error becomes an exit status
        code, text = exit_status(exc)
        _error_line(text)
        if debug:
            traceback.print_exc()
        return code
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)


def console_main() -> None:  # pragma: no cover - thin wrapper
    """Entry point of the ``handwrite`` console script.

    The image command ends with :func:`os._exit` once its output is flushed: its files are
    complete (written and renamed by then) and nothing is left to clean up, while the
    interpreter's own teardown (freeing NumPy, SciPy, Drake, OpenCV and their modules) would
    take another 0.2-1 s. Subcommands (training, batch on Ray, ...) exit normally, and
    :func:`main` (tests, Python callers) always returns.
    """
    argv = sys.argv[1:]
    code = main(argv)
    if argv and argv[0] in COMMANDS:
        sys.exit(code)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: nothing more can be said
            pass
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
