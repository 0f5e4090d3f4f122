"""``handwrite batch``: many images on Ray, each through the same run as ``handwrite IMAGE``.

Each Ray worker is an actor that builds one :class:`handwriting.pipeline.Pipeline` once (the
model, the planner and the simulator: Drake objects, which do not pickle, never leave it) and
then runs :func:`handwriting.pipeline.run` on the images it is given; only paths, settings and
result dictionaries cross processes. By default the batch starts a local Ray with ``--workers``
CPUs; ``--address`` joins a running cluster (images and ``--out`` must then be on a file system
every node sees).

``DIR/<stem>/`` gets each image's single-run files (stems that collide get ``-2``, ``-3``, ...
in input order); ``DIR/batch.json`` one entry per image (:func:`entry`), rewritten as items
finish, so an interrupted batch keeps what it did. A rerun skips the images already done with
the same settings and the same bytes (:func:`settings_hash`, the image's sha256) without
starting Ray. An image that cannot be read fails in the driver, before any worker is started.
Ray is imported only here, and only when there is work for it.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import json
import logging
import os
import socket
import sys
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from common.files import atomic_write_text
from handwriting import argtypes
from handwriting.errors import HandwriteError, OutputError, exit_status

BATCH_FILE = "batch.json"
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
INSTALL_HINT = "handwrite batch runs on Ray, which is not installed: pip install '.[scale]'"


class BatchUsageError(HandwriteError):
    """Bad batch usage: a missing or empty INPUT, an unusable DIR, Ray not installed (exit 2)."""


class ClusterError(HandwriteError):
    """The Ray cluster at ``--address`` cannot be reached (exit 3)."""

    exit_code = 3


@dataclass(frozen=True)
class BatchSettings:
    """The settings every item of a batch runs with (those of ``handwrite IMAGE``)."""

    robot: str = "iiwa"
    simulate: bool = True
    record: bool = True
    rate_hz: float = 100.0
    style: str | None = None
    seed: int = 0

    def run_config(self, image: Path, out: Path) -> Any:
        """The :class:`handwriting.pipeline.RunConfig` of one item."""
        from handwriting.pipeline import RunConfig

        return RunConfig(
            image=image,
            robot=self.robot,
            out=out,
            simulate=self.simulate,
            record=self.record and self.simulate,
            rate_hz=self.rate_hz,
            seed=self.seed,
            style=self.style,
        )


def settings_hash(settings: BatchSettings) -> str:
    """A short hash of the settings, the package version and the shipped model's weights: items
    done with another hash run again."""
    from importlib.metadata import PackageNotFoundError, version

    from handwriting.inference import default_weights_path

    try:
        ver = version("handwrite")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        ver = "source"
    model = file_sha256(default_weights_path())
    text = json.dumps({"settings": asdict(settings), "version": ver, "model": model}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def file_sha256(path: Path) -> str | None:
    """The sha256 of a file's bytes (:func:`handwriting.inference.file_sha256`; None when it
    cannot be read)."""
    from handwriting.inference import file_sha256 as sha256_of

    try:
        return sha256_of(path)
    except OSError:
        return None


# ------------------------------------------------------------------------------------ inputs


@dataclass(frozen=True)
class Item:
    """One image of the batch and the name of its output folder inside DIR."""

    image: Path
    name: str


def collect_images(inputs: Sequence[Path]) -> list[Path]:
    """The image files of ``inputs``: files as given, folders' image files (by suffix, sorted by
    name, not recursive); each file once, in input order.

    Raises
    ------
    BatchUsageError
        An input does not exist, a folder holds no image, or there is nothing at all.
    """
    out: list[Path] = []
    for p in inputs:
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.is_file() and q.suffix.lower() in IMAGE_SUFFIXES)
            if not found:
                raise BatchUsageError(f"folder {str(p)!r} holds no image ({', '.join(IMAGE_SUFFIXES)})")
            out += found
        elif p.is_file():
            out.append(p)
        else:
            raise BatchUsageError(f"input {str(p)!r} does not exist")
    if not out:
        raise BatchUsageError("no input images")
    seen: set[Path] = set()
    unique = []
    for p in out:
        key = p.resolve()
        if key not in seen:
            seen.add(key)
            unique.append(key)
    return unique


def name_items(images: Sequence[Path]) -> list[Item]:
    """Output folder names: each image's stem, ``stem-2``, ``stem-3``, ... when stems collide."""
    used: set[str] = set()
    items = []
    for img in images:
        name, k = img.stem, 1
        while name in used:
            k += 1
            name = f"{img.stem}-{k}"
        used.add(name)
        items.append(Item(img, name))
    return items


def check_out_dir(out: Path) -> None:
    """Refuse an output folder that is a file or cannot be created or written (nothing written)."""
    from handwriting.outpaths import check_output_folder

    try:
        check_output_folder(out)
    except OutputError as exc:
        raise BatchUsageError(str(exc)) from None


def check_settings(settings: BatchSettings) -> None:
    """Refuse bad settings before any work (an unknown robot or style, a bad rate)."""
    from handwriting.inference import HUMAN_STYLE, PAPER_STYLE
    from handwriting.stages import check_settings as check_run
    from robots.registry import get_robot

    if settings.style is not None and settings.style not in (HUMAN_STYLE, PAPER_STYLE):
        raise BatchUsageError(f"unknown style {settings.style!r} (choose from {HUMAN_STYLE}, {PAPER_STYLE})")
    spec = get_robot(settings.robot)
    check_run(settings.run_config(Path("image.png"), Path(".")), spec)


# ------------------------------------------------------------------------------------ one item


def headline(report: dict) -> dict[str, float | None]:
    """The figures batch.json keeps of a report: motion duration (s), the largest limit ratios,
    the pen tip's tracking rms (mm; None without simulation)."""
    tr = report.get("trajectory") or {}
    tk = report.get("tracking") or {}
    keys = ("max_velocity_ratio", "max_acceleration_ratio", "max_jerk_ratio", "max_torque_ratio")
    ratios = {k: tr.get(k, tk.get(k)) for k in keys if tr.get(k, tk.get(k)) is not None}
    return {"duration_s": tr.get("duration_s"), **ratios, "tip_rms_mm": tk.get("tip_rms_mm")}


def _failed(exc: BaseException, t0: float) -> dict:
    """The result of an item that failed with ``exc`` (its exit status and one-line message, as
    the single command would give them), started at ``t0`` (:func:`time.perf_counter`)."""
    code, text = exit_status(exc)
    return {"status": "failed", "exit_code": code, "error": text, "seconds": time.perf_counter() - t0}


def run_item(pipeline: Any, settings: BatchSettings, image: Path, out: Path) -> dict:
    """Run one image with a ready pipeline; never raises: failures become the entry's status."""
    from handwriting.pipeline import run

    t0 = time.perf_counter()
    try:
        result = run(settings.run_config(image, out), pipeline=pipeline)
    except Exception as exc:  # noqa: BLE001 - a failed item never stops the others
        return _failed(exc, t0)
    t = result.report.get("timing_s", {})
    stages = float(sum(v for k, v in t.items() if k not in ("total", "setup")))
    return {
        "status": "done",
        "exit_code": 0,
        "error": None,
        "seconds": time.perf_counter() - t0,
        "stage_seconds": stages,
        "figures": headline(result.report),
    }


class Worker:
    """A Ray actor's state: one Pipeline for the batch's robot, built once."""

    def __init__(self, settings: dict) -> None:
        import cv2

        from handwriting.pipeline import Pipeline

        # One core per actor: OpenCV's own thread pool would otherwise spread each image over
        # every core and the actors would slow each other down.
        cv2.setNumThreads(1)
        self.settings = BatchSettings(**settings)
        t0 = time.perf_counter()
        self.pipeline = Pipeline(self.settings.robot, None, simulate=self.settings.simulate)
        self.setup_s = time.perf_counter() - t0

    def ready(self) -> float:
        """The pipeline's setup time, s (call it to wait for the actor)."""
        return self.setup_s

    def run(self, image: str, out: str) -> dict:
        return run_item(self.pipeline, self.settings, Path(image), Path(out))


# ------------------------------------------------------------------------------------ Ray


def _require_ray() -> None:
    if importlib.util.find_spec("ray") is None:
        raise BatchUsageError(INSTALL_HINT)


def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """Refuse, quickly, a ``host:port`` address nothing listens on ("auto" and ``ray://`` are
    left to Ray)."""
    if address == "auto" or "://" in address:
        return
    host, _, port = address.rpartition(":")
    try:
        socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout).close()
    except (OSError, ValueError) as exc:
        raise ClusterError(f"cannot reach the Ray cluster at {address!r} ({exc})") from None


def start_ray(workers: int, address: str | None) -> Any:
    """Import Ray and join ``address`` or start a quiet local Ray with ``workers`` CPUs."""
    _require_ray()
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    os.environ.setdefault("RAY_DEDUP_LOGS", "0")
    import ray

    quiet: dict[str, Any] = {"logging_level": logging.ERROR, "log_to_driver": False, "configure_logging": True}
    if address is not None:
        _check_reachable(address)
        try:
            ray.init(address=address, **quiet)
        except Exception as exc:  # noqa: BLE001 - Ray raises several types for an unusable cluster
            raise ClusterError(
                f"cannot join the Ray cluster at {address!r} ({' '.join(str(exc).split())[:200]})"
            ) from None
    else:
        ray.init(num_cpus=workers, include_dashboard=False, object_store_memory=100 * 2**20, **quiet)
    return ray


def _actor(ray: Any, settings: BatchSettings) -> Any:
    cls = ray.remote(num_cpus=1, max_restarts=2, max_task_retries=0)(Worker)
    return cls.remote(asdict(settings))


def dispatch(
    ray: Any,
    settings: BatchSettings,
    jobs: Sequence[tuple[Item, Path]],
    workers: int,
    done: Callable[[Item, dict], None],
) -> float:
    """Run ``jobs`` (item, output folder) on ``workers`` actors, one item per idle actor;
    ``done(item, result)`` as each finishes. Returns when the actors were ready
    (:func:`time.perf_counter`)."""
    actors = [_actor(ray, settings) for _ in range(max(1, min(workers, len(jobs))))]
    ray.get([a.ready.remote() for a in actors])
    t_ready = time.perf_counter()
    queue = deque(jobs)
    pending: dict[Any, tuple[Any, Item, float]] = {}
    idle = list(actors)
    while queue or pending:
        while idle and queue:
            actor, (item, out) = idle.pop(), queue.popleft()
            pending[actor.run.remote(str(item.image), str(out))] = (actor, item, time.perf_counter())
        ready, _ = ray.wait(list(pending), num_returns=1)
        for ref in ready:
            actor, item, t0 = pending.pop(ref)
            try:
                result = ray.get(ref)
            except Exception as exc:  # noqa: BLE001 - the worker process died (Ray restarts the actor)
                result = {
                    "status": "failed",
                    "exit_code": 1,
                    "error": f"worker failed: {type(exc).__name__}",
                    "seconds": time.perf_counter() - t0,
                }
            idle.append(actor)
            done(item, result)
    return t_ready


# ------------------------------------------------------------------------------------ the batch


@dataclass
class BatchResult:
    """What :func:`run_batch` did: the entries (input order), timings (s) and the exit status."""

    entries: list[dict]
    seconds: float
    items_seconds: float
    dispatched: int
    exit_code: int

    def counts(self) -> dict[str, int]:
        return {s: sum(e["status"] == s for e in self.entries) for s in ("done", "failed", "skipped")}


def entry(item: Item, out: Path, shash: str, sha: str | None, result: dict) -> dict:
    """One batch.json entry: image, folder, status (done / failed / skipped), exit code, error
    line, seconds, the stage seconds of the run, the headline figures, the settings hash and the
    image's sha256."""
    return {
        "image": str(item.image),
        "out": str(out / item.name),
        "status": result["status"],
        "exit_code": result["exit_code"],
        "error": result.get("error"),
        "seconds": round(result["seconds"], 4),
        "stage_seconds": result.get("stage_seconds"),
        "figures": result.get("figures"),
        "settings_hash": shash,
        "image_sha256": sha,
    }


def _previous(out: Path) -> tuple[str | None, dict[str, dict]]:
    """The settings hash and the entries (by image path) of an earlier batch.json in ``out``
    (None and empty when none is readable)."""
    try:
        doc = json.loads((out / BATCH_FILE).read_text())
    except (OSError, ValueError):
        return None, {}
    items = doc.get("items", []) if isinstance(doc, dict) else doc
    shash = doc.get("settings_hash") if isinstance(doc, dict) else None
    return shash, {e["image"]: e for e in items if isinstance(e, dict) and "image" in e}


def _skippable(prev: dict | None, item: Item, out: Path, shash: str, sha: str | None) -> bool:
    return (
        prev is not None
        and prev.get("status") in ("done", "skipped")
        and prev.get("settings_hash") == shash
        and sha is not None
        and prev.get("image_sha256") == sha
        and prev.get("out") == str(out / item.name)
        and (out / item.name / "report.json").is_file()
    )


def _precheck(image: Path) -> dict | None:
    """A failed result when the image cannot be read (:func:`handwriting.images.read_image`)."""
    from handwriting.image_files import read_image

    t0 = time.perf_counter()
    try:
        read_image(image)
    except Exception as exc:  # noqa: BLE001
        return _failed(exc, t0)
    return None


def _write(out: Path, settings: BatchSettings, shash: str, entries: list[dict | None], run: dict | None = None) -> None:
    doc: dict[str, Any] = {"settings": asdict(settings), "settings_hash": shash}
    if run is not None:
        doc["run"] = run
    doc["items"] = [e for e in entries if e is not None]
    atomic_write_text(out / BATCH_FILE, json.dumps(doc, indent=2) + "\n")


def run_batch(
    inputs: Sequence[Path],
    out: Path,
    settings: BatchSettings,
    *,
    workers: int = 2,
    address: str | None = None,
    progress: bool = True,
) -> BatchResult:
    """Run every image of ``inputs`` into ``out`` (module docstring); returns the entries.

    Raises
    ------
    BatchUsageError
        Bad inputs, output folder or settings; Ray missing (nothing is written then).
    ClusterError
        ``address`` cannot be reached.
    """
    t0 = time.perf_counter()
    _require_ray()
    items = name_items(collect_images(inputs))
    check_out_dir(out)
    out = out.resolve()
    shash = settings_hash(settings)
    prev_hash, prev = _previous(out)
    if prev_hash != shash:  # a batch.json with this hash was written after the same check
        check_settings(settings)
    if address is not None:
        _check_reachable(address)
    entries: list[dict | None] = [None] * len(items)
    jobs = []
    for i, item in enumerate(items):
        sha = file_sha256(item.image)
        p = prev.get(str(item.image))
        if _skippable(p, item, out, shash, sha):
            assert p is not None
            entries[i] = dict(p, status="skipped", seconds=0.0)
        elif (bad := _precheck(item.image)) is not None:
            entries[i] = entry(item, out, shash, sha, bad)
        else:
            jobs.append((i, item, sha))
    out.mkdir(parents=True, exist_ok=True)
    _write(out, settings, shash, entries)
    t_items = _run_jobs(jobs, out, settings, shash, entries, workers, address, progress)
    result = [e for e in entries if e is not None]
    code = 3 if any(e["status"] == "failed" for e in result) else 0
    res = BatchResult(result, time.perf_counter() - t0, t_items, len(jobs), code)
    _write(
        out,
        settings,
        shash,
        entries,
        {
            "seconds": round(res.seconds, 3),
            "items_seconds": round(t_items, 3),
            "workers": workers,
            "dispatched": len(jobs),
            "address": address,
            **res.counts(),
        },
    )
    return res


def _run_jobs(
    jobs: list[tuple[int, Item, str | None]],
    out: Path,
    settings: BatchSettings,
    shash: str,
    entries: list[dict | None],
    workers: int,
    address: str | None,
    progress: bool,
) -> float:
    """Run the jobs on Ray with a progress bar, writing batch.json as each finishes; returns the
    seconds from the actors being ready to the last result (0 without jobs)."""
    if not jobs:
        return 0.0
    from tqdm import tqdm

    ray = start_ray(workers, address)
    index = {item: (i, sha) for i, item, sha in jobs}
    try:
        with tqdm(
            total=len(jobs),
            desc="batch",
            unit="image",
            file=sys.stderr,
            disable=None if progress else True,
            dynamic_ncols=True,
        ) as bar:

            def done(item: Item, result: dict) -> None:
                i, sha = index[item]
                entries[i] = entry(item, out, shash, sha, result)
                _write(out, settings, shash, entries)
                bar.update(1)
                bar.set_postfix_str(f"{item.name}: {result['status']}")

            t_ready = dispatch(ray, settings, [(item, out / item.name) for _, item, _ in jobs], workers, done)
            return time.perf_counter() - t_ready
    finally:
        ray.shutdown()


# ------------------------------------------------------------------------------------ command line


def batch_parser(parser_cls: type) -> argparse.ArgumentParser:
    p = parser_cls(
        prog="handwrite batch",
        description="Run many images on Ray: DIR/<stem>/ per image and DIR/batch.json (pip install '.[scale]').",
    )
    p.add_argument("inputs", nargs="+", type=Path, metavar="INPUT", help="image files or folders of images")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument("--robot", default="iiwa", help="robot arm: iiwa, panda or ur5e (default iiwa)")
    p.add_argument(
        "--workers",
        type=argtypes.positive_int,
        default=max(1, min(2, os.cpu_count() or 1)),
        help="Ray workers, one Pipeline each (default min(2, CPUs); a local Ray gets this many CPUs)",
    )
    p.add_argument("--address", default=None, help="join the Ray cluster at this address (host:port or auto)")
    p.add_argument("--no-sim", action="store_true", help="stop after planning (no simulation, no recording)")
    p.add_argument("--no-record", action="store_true", help="simulate but write no recording.html")
    p.add_argument(
        "--rate", type=argtypes.positive_float, default=100.0, help="joints.csv sample rate in Hz (default 100)"
    )
    p.add_argument("--style", default=None, metavar="STYLE", help="pen convention: human (default) or paper")
    p.add_argument("--debug", action="store_true")
    return p


def cli_batch(argv: Sequence[str], parser_cls: type) -> int:
    """``handwrite batch``: returns 0 when every item is done (or skipped), 3 when some failed."""
    args = batch_parser(parser_cls).parse_args(list(argv))
    settings = BatchSettings(
        robot=args.robot,
        simulate=not args.no_sim,
        record=not (args.no_record or args.no_sim),
        rate_hz=args.rate,
        style=args.style,
    )
    res = run_batch(args.inputs, args.out, settings, workers=args.workers, address=args.address)
    c = res.counts()
    rate = f" ({res.dispatched / res.items_seconds:.2f} images/s on the workers)" if res.items_seconds > 0 else ""
    print(
        f"batch: {c['done']} done, {c['failed']} failed, {c['skipped']} skipped in {res.seconds:.1f} s{rate}; "
        f"{args.out / BATCH_FILE}"
    )
    for e in res.entries:
        if e["status"] == "failed":
            print(f"  failed: {e['image']}: {e['error']}", file=sys.stderr)
    return res.exit_code
