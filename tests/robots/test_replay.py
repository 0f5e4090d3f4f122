"""The meshcat replay (self-contained HTML that renders in headless Chromium) and drawing.png."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path
from typing import IO

import cv2
import numpy as np
import pytest

from planners.planner import Planner
from robots.registry import get_robot
from robots.replay import (
    ReplayInfo,
    draw_picture,
    draw_run_picture,
    ink_on_paper_mm,
    planned_on_paper_mm,
    record_html,
    runs_of_values,
)
from robots.simulate import Simulator

_RUN: dict[str, tuple] = {}


def _run() -> tuple:
    """One simulated run of the iiwa writing a two-stroke "4" (shared by the tests here)."""
    if not _RUN:
        spec = get_robot("iiwa")
        s = np.linspace(0.0, 1.0, 60)[:, None]
        first = np.concatenate([[25.0, 8.0] + s * [-13.0, 17.0], [12.0, 25.0] + s[1:] * [17.0, 0.0]])
        second = [23.0, 15.0] + s * [0.0, 17.0]
        strokes = [first, second]
        plan = Planner(spec).plan(strokes, height_m=0.025)
        _RUN["run"] = (spec, strokes, Simulator(spec).run(plan.trajectory))
    return _RUN["run"]


def test_runs_of_values():
    assert runs_of_values(np.array([0, 0, 1, 1, 1, 3])) == [(0, 2), (2, 5), (5, 6)]
    assert runs_of_values(np.array([], int)) == []


def test_record_html_is_self_contained_and_atomic(tmp_path):
    spec, _, res = _run()
    out = tmp_path / "recording.html"
    info = record_html(spec, res, out)
    assert isinstance(info, ReplayInfo)
    assert out.is_file() and out.stat().st_size == info.size_bytes
    assert sorted(p.name for p in tmp_path.iterdir()) == ["recording.html"]  # no temporary left
    assert os.stat(out).st_mode & 0o044  # an ordinary readable file, not mkstemp's 0600
    html = out.read_text()
    assert html.lstrip().lower().startswith("<!doctype html") or "<html" in html[:500].lower()
    assert "<script src=" not in html.replace(" ", "").replace("'", '"')  # every script inlined
    assert 1_000_000 < info.size_bytes < 20_000_000
    assert info.frames == len(np.arange(0.0, res.times[-1] + 0.5 / 30, 1 / 30))
    # At least one ink mesh per stroke, and about one per 50 ms of ink.
    ink_s = sum(t[-1] - t[0] for t in res.ink_times)
    assert len(res.ink) <= info.ink_chunks <= len(res.ink) + ink_s / 0.05 + 1
    assert info.duration_s == pytest.approx(res.times[-1])


def test_record_html_rejects_another_robots_run(tmp_path):
    spec, _, res = _run()
    with pytest.raises(ValueError, match="not of 'panda'"):
        record_html(get_robot("panda"), res, tmp_path / "x.html")
    with pytest.raises(ValueError, match="fps"):
        record_html(spec, res, tmp_path / "x.html", fps=0.0)
    assert list(tmp_path.iterdir()) == []


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def _screenshot(browser: str, html: Path, png: Path, profile: Path, budget_ms: int, log: IO[bytes]) -> subprocess.Popen:
    return subprocess.Popen(
        [
            browser,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={profile}",
            f"--screenshot={png}",
            "--window-size=640,480",
            f"--virtual-time-budget={budget_ms}",
            # Without it Chromium 156 hung (no screenshot, 30 s) in 4 of 10 tries with WebGL
            # under virtual time while another one ran; with it, 40 of 40 wrote the same bytes.
            "--run-all-compositor-stages-before-draw",
            "--enable-unsafe-swiftshader",  # software WebGL, opted in (its silent fallback is deprecated)
            html.resolve().as_uri(),
        ],
        stdout=subprocess.DEVNULL,
        stderr=log,
        start_new_session=True,  # its own process group: killed whole if it hangs
    )


def _take_screenshot(browser: str, html: Path, png: Path, work: Path, budget_ms: int, tries: int = 3) -> None:
    """A headless Chromium screenshot of ``html`` into ``png``. Chromium now and then hangs after
    (or instead of) writing its screenshot: a screenshot that is written and stays the same for
    2 s counts, the browser's process group is killed after 60 s, and a try without one is
    repeated (``tries`` in all)."""
    for k in range(tries):
        png.unlink(missing_ok=True)
        with open(work / f"chromium-{k}.log", "wb") as log:
            proc = _screenshot(browser, html, png, work / f"profile-{k}", budget_ms, log)
        t_end, last, stable_since = time.monotonic() + 60.0, -1, 0.0
        try:
            while proc.poll() is None and time.monotonic() < t_end:
                size = png.stat().st_size if png.exists() else -1
                if size > 0 and size == last:
                    if time.monotonic() - stable_since > 2.0:
                        break
                else:
                    last, stable_since = size, time.monotonic()
                time.sleep(0.2)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        if png.exists() and png.stat().st_size > 0 and cv2.imread(str(png)) is not None:
            return
    tail = (work / f"chromium-{tries - 1}.log").read_text(errors="replace").splitlines()[-3:]
    pytest.fail(f"headless Chromium wrote no screenshot of {html} in {tries} tries; its last log lines: {tail}")


def _count(img: np.ndarray, rgb: tuple[int, int, int], tol: int) -> int:
    bgr = np.array(rgb[::-1], int)
    return int(np.sum(np.all(np.abs(img.astype(int) - bgr) <= tol, axis=2)))


def _commands(html: str) -> list[dict]:
    """The meshcat commands embedded in a StaticHtml page (base64 msgpack)."""
    import base64
    import re

    import umsgpack  # meshcat's own dependency

    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def test_ink_appears_as_it_is_drawn(tmp_path):
    spec, _, res = _run()
    out = tmp_path / "recording.html"
    info = record_html(spec, res, out, fps=30.0, show_plan=True)
    cmds = _commands(out.read_text())
    objects = {c["path"] for c in cmds if c["type"] == "set_object"}
    ink_paths = sorted(p for p in objects if p.startswith("/ink/"))
    assert len(ink_paths) == info.ink_chunks
    assert {"/plan/stroke_000", "/plan/stroke_001"} <= objects
    assert any("paper_visual" in p for p in objects) and any("pen_barrel" in p for p in objects)
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    assert anim["options"]["play"] is True
    tracks = {a["path"]: a["clip"]["tracks"] for a in anim["animations"]}
    # Every ink chunk is hidden at the start and shown at the frame where its last sample is
    # inked, in drawing order, within the run.
    shown = []
    for p in ink_paths:
        (tr,) = tracks[p]
        assert tr["name"] == ".visible" and tr["type"] == "boolean"
        assert tr["keys"][0] == {"time": 0, "value": False} and tr["keys"][-1]["value"] is True
        shown.append(tr["keys"][-1]["time"])
    assert shown == sorted(shown)
    first_ink = min(t[0] for t in res.ink_times)
    assert shown[0] >= round(first_ink * 30) and shown[-1] <= info.frames
    # The arm moves: its bodies carry transform tracks over the whole recording.
    body = [t for path, t in tracks.items() if "iiwa_link_7" in path]
    assert body and len(body[0][0]["keys"]) == info.frames


@pytest.mark.slow
@pytest.mark.skipif(
    _chromium() is None, reason="needs Debian's chromium (apt-get install chromium; .ci/run installs it)"
)
def test_replay_renders_in_headless_chromium(tmp_path):
    spec, _, res = _run()
    c = np.asarray(spec.writing_area.centre)
    html = tmp_path / "recording.html"
    # Pure green, wide ink so that it is unmistakable in a small screenshot.
    record_html(
        spec,
        res,
        html,
        ink_rgba=(0.0, 1.0, 0.0, 1.0),
        ink_width_m=3e-3,
        show_plan=False,
        camera=(c + [0.16, -0.22, 0.26], c + [-0.06, 0.0, 0.06]),
    )
    png = tmp_path / "shot.png"
    # The replay lasts 1.2 s; 4 s of page time is after its end.
    _take_screenshot(_chromium(), html, png, tmp_path, 4000)
    img = cv2.imread(str(png))
    assert img is not None and img.shape == (480, 640, 3)
    colours = np.unique(img.reshape(-1, 3) // 8, axis=0)
    assert len(colours) > 200  # a rendered, shaded scene, not a blank page (measured: ~490)
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    # The iiwa's orange (1, 0.42, 0.04) in some shade (measured: ~9000 pixels), the paper, the ink.
    orange = (hsv[..., 0] >= 5) & (hsv[..., 0] <= 18) & (hsv[..., 1] > 200) & (hsv[..., 2] > 60)
    assert orange.sum() > 2000
    assert _count(img, (232, 232, 230), 20) > 5000
    green = (hsv[..., 0] >= 35) & (hsv[..., 0] <= 85) & (hsv[..., 1] > 80) & (hsv[..., 2] > 80)
    assert green.sum() > 60  # measured: ~110 (nothing else in the scene is green)


def test_draw_picture(tmp_path):
    spec, strokes, res = _run()
    image = np.zeros((40, 40), np.uint8)
    for s in strokes:
        cv2.polylines(image, [np.round(s * 16).astype(np.int32).reshape(-1, 1, 2)], False, 255, 2, cv2.LINE_AA, 4)
    ink = ink_on_paper_mm(res, spec)
    plan = planned_on_paper_mm(res, spec)
    assert len(ink) == len(plan) == 2
    # Ink and plan are in mm on the paper; the "4" is 25 mm tall.
    pts = np.concatenate(plan)
    assert pts[:, 1].max() - pts[:, 1].min() == pytest.approx(25.0, abs=0.5)
    out = draw_picture(image, strokes, ink, tmp_path / "drawing.png", planned_on_paper=plan, title="iiwa: a 4")
    assert out == tmp_path / "drawing.png"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["drawing.png"]
    img = cv2.imread(str(out))
    assert img is not None and img.shape[0] > 300 and img.shape[1] > 600
    h, w = img.shape[:2]
    left, right = img[:, : w // 2], img[:, w // 2 :]
    # Predicted path in red over the input, start marked green; ink dark blue on the right.
    red = (left[..., 2] > 180) & (left[..., 1] < 90) & (left[..., 0] < 90)
    assert red.sum() > 300
    assert int(np.sum((left[..., 1] > 140) & (left[..., 2] < 90) & (left[..., 0] < 90))) > 40
    blue = (right[..., 0] > 100) & (right[..., 1] < 60) & (right[..., 2] < 40)
    assert blue.sum() > 500
    # The run itself may be given with its robot; a large float image is scaled down.
    big = cv2.resize(image, (400, 400)).astype(np.float32) / 255.0
    draw_run_picture(big, [s * 10 for s in strokes], res, spec, tmp_path / "run.png", title="from the run")
    assert cv2.imread(str(tmp_path / "run.png")).shape == img.shape
    # Colour RGBA input (dark ink on light paper) and a float image work too.
    rgba = np.dstack([255 - image] * 3 + [np.full_like(image, 255)])
    draw_picture(rgba, np.concatenate(strokes), ink, tmp_path / "rgba.png")
    draw_picture(image / 255.0, None, [], tmp_path / "empty.png")
    assert cv2.imread(str(tmp_path / "empty.png")) is not None
    with pytest.raises(ValueError, match="shape"):
        draw_picture(np.zeros((4, 4, 2)), None, ink, tmp_path / "bad.png")
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        draw_picture(image, np.zeros((5, 3)), ink, tmp_path / "bad.png")
    assert not (tmp_path / "bad.png").exists()


def _canonical(html: str) -> list[str]:
    """The page's meshcat commands (:func:`_commands`) as text, with the objects' UUIDs
    (numbered in creation order, so they differ between recorders that created other objects
    first) replaced by their order of appearance in each command."""
    import re

    def plain(v):  # msgpack extension values (typed arrays) as (code, bytes)
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        if isinstance(v, list):
            return [plain(x) for x in v]
        return (v.type, v.data) if type(v).__name__ == "Ext" else v

    out = []
    for cmd in _commands(html):
        ids: dict[str, str] = {}
        out.append(
            re.sub(
                r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}",
                lambda m, ids=ids: ids.setdefault(m.group(0), f"uuid{len(ids)}"),
                repr(plain(cmd)),
            )
        )
    return out


def test_static_html_is_drakes_static_html():
    """The fast page builder gives StaticHtml's bytes for a real recording."""
    from robots.replay import Recorder, static_html

    spec, _, res = _run()
    rec = Recorder(spec)
    rec.record(res, os.devnull)

    class ZipOnly:  # the fast path only: a fallback to StaticHtml would make the check below vacuous
        def StaticZip(self):
            return rec.meshcat.StaticZip()

        def StaticHtml(self):
            raise AssertionError("static_html fell back to Meshcat.StaticHtml")

    fast = static_html(ZipOnly())
    assert fast == rec.meshcat.StaticHtml()
    assert '<script type="text/javascript" src=' not in fast and "casAssets" in fast


def test_a_reused_recorder_writes_what_a_fresh_one_writes(tmp_path):
    """A Pipeline keeps one Recorder: the previous run's ink, plan line and frames must go."""
    from robots.replay import Recorder

    spec, _, res = _run()
    reused = Recorder(spec)
    reused.record(res, tmp_path / "a.html", show_plan=True, ink_width_m=2e-3, camera=((1, 1, 1), (0, 0, 0)))
    info = reused.record(res, tmp_path / "b.html")
    fresh = record_html(spec, res, tmp_path / "c.html")
    a, b, c = (_canonical((tmp_path / f"{n}.html").read_text()) for n in "abc")
    assert len(b) == len(c) > 20 and b == c  # the same scene and recording, command by command
    assert a != c
    assert info.frames == fresh.frames and info.ink_chunks == fresh.ink_chunks
    with pytest.raises(ValueError, match="recorder is for 'iiwa' at 30 fps"):
        record_html(spec, res, tmp_path / "d.html", fps=25.0, recorder=reused)
