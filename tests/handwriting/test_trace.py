"""handwriting.trace: the product's image-to-path step (digits -> network -> refinement -> image
pixels), the one pipeline.run uses; and the photographed digits' loops."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import handwriting
from handwriting.affine import invert_affine, map_points
from handwriting.errors import BlankImageError, ModelError
from handwriting.images import preprocess
from handwriting.ink import medial_axis_points
from handwriting.photographed import LOOPS, enclosed_area, ink_holes, loops_closed, photograph
from handwriting.refine import chamfer
from handwriting.tracing import trace_details

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
PHOTOS = EXAMPLES / "photographed"


@pytest.fixture(scope="module")
def model():
    return handwriting.load_model()


def test_trace_is_a_function_of_the_package_even_after_its_module_is_imported():
    import handwriting.tracing  # noqa: F401

    assert callable(handwriting.trace) and "trace" in handwriting.__all__


def test_one_path_per_digit_left_to_right_in_image_pixels(model):
    paths = handwriting.trace(EXAMPLES / "number2026.png", model=model)
    assert len(paths) == 4 and all(p.shape == (301, 2) and p.dtype == np.float64 for p in paths)
    centres = [p[:, 0].mean() for p in paths]
    assert centres == sorted(centres)
    # in the image's pixels: on the ink of the 571 x 307 page
    from handwriting.ink import ink_mask

    ink = ink_mask(EXAMPLES / "number2026.png")
    assert ink.shape == (307, 571)
    for p in paths:
        r = np.clip(p[:, 1].astype(int), 0, 306)
        c = np.clip(p[:, 0].astype(int), 0, 570)
        assert ink[r, c].mean() > 0.9


def test_without_refinement_trace_is_the_network_mapped_back(model):
    x, a = preprocess(EXAMPLES / "digit3.png", return_transform=True)
    raw = handwriting.trace(EXAMPLES / "digit3.png", refine=False, model=model)
    np.testing.assert_allclose(raw[0], map_points(a, model.predict_trajectories(x[None])[0]), atol=1e-6)
    t = trace_details(EXAMPLES / "digit3.png", model=model)
    assert t.refined and t.params.shape == (1, 55) and t.paths_net.shape == (1, 301, 2)
    np.testing.assert_allclose(t.paths[0], map_points(t.digits[0].transform, t.paths_net[0]), atol=1e-9)
    np.testing.assert_allclose(t.predicted_net[0], model.predict_trajectories(x[None])[0], atol=1e-6)
    # the refined trace keeps the unrefined one: its network paths are trace(refine=False)'s, bit for bit
    np.testing.assert_array_equal(t.network_paths[0], raw[0])


def test_trace_images_is_trace_of_each_image_joined(model):
    from handwriting.tracing import trace_images, trace_images_details

    files = [EXAMPLES / "digit7.jpg", EXAMPLES / "number2026.png"]
    paths, refused = trace_images(files, model, "human")
    assert refused == 0 and [len(p) for p in paths] == [301, 4 * 301]
    for f, p in zip(files, paths):
        np.testing.assert_array_equal(p, np.concatenate(handwriting.trace(f, "human", model=model)))
    traced, _ = trace_images_details(files, model, "human", refine=False)
    raw = [np.concatenate(handwriting.trace(f, "human", refine=False, model=model)) for f in files]
    for t, r in zip(traced, raw):
        np.testing.assert_array_equal(np.concatenate(t.paths), r)


def test_style_and_bad_input(model):
    human = handwriting.trace(EXAMPLES / "digit3.png", model=model)
    paper = handwriting.trace(EXAMPLES / "digit3.png", style="paper", model=model)
    assert np.abs(human[0] - paper[0]).max() > 1.0  # the style decides the pen motion
    with pytest.raises(ModelError, match="unknown style"):
        handwriting.trace(EXAMPLES / "digit3.png", style="cursive", model=model)
    with pytest.raises(BlankImageError):
        handwriting.trace(np.full((64, 64), 200, np.uint8), model=model)


def test_the_pipeline_writes_what_trace_returns(tmp_path, model):
    from handwriting.pipeline import RunConfig, run

    for refine in (True, False):
        res = run(RunConfig(image=EXAMPLES / "digit2.png", out=tmp_path / str(refine), simulate=False, refine=refine))
        p = handwriting.trace(EXAMPLES / "digit2.png", refine=refine, model=model)[0]
        box = res.report["digits"][0]["path_box_px"]
        np.testing.assert_allclose(box, [*p.min(axis=0), *p.max(axis=0)], atol=1e-6)
        assert res.report["refined"] is refine
        dmp = json.loads((tmp_path / str(refine) / "dmp.json").read_text())
        assert len(dmp["digits"]) == 1


def _photos() -> list[dict]:
    return json.loads((PHOTOS / "index.json").read_text())["digits"]


def test_photographed_set_is_what_its_maker_writes(rng):
    """The committed JPEGs' index: labels, holes mapped from the MNIST digit."""
    entries = _photos()
    assert len(entries) == 21 and sorted({e["label"] for e in entries}) == list(range(10))
    for e in entries:
        assert (PHOTOS / e["file"]).is_file() and len(e["holes_page_px"]) == LOOPS.get(e["label"], 0)
    # the maker itself: an MNIST-like ring photographed keeps its hole where the map says
    ring = np.zeros((28, 28), np.uint8)
    yy, xx = np.mgrid[0:28, 0:28]
    ring[np.abs(np.hypot(xx - 13.5, (yy - 13.5) * 0.7) - 6) < 1.6] = 255
    page, a = photograph(ring, rng)
    assert page.shape == (320, 320, 3) and page.dtype == np.uint8
    (hole,) = ink_holes(ring)
    c = map_points(a, hole)
    assert page[int(c[1]), int(c[0])].mean() > 120  # paper, not ink, at the hole's centre


def _closed(model, refine: bool) -> tuple[int, int, list[str]]:
    closed, total, missed = 0, 0, []
    for e in _photos():
        if not e["holes_page_px"]:
            continue
        t = trace_details(PHOTOS / e["file"], refine=refine, model=model)
        assert len(t.digits) == 1
        back = invert_affine(t.digits[0].transform)
        ok = loops_closed(t.paths_net[0], [map_points(back, np.array(h)) for h in e["holes_page_px"]])
        closed, total = closed + sum(ok), total + len(ok)
        missed += [e["file"]] * (len(ok) - sum(ok))
    return closed, total, missed


def test_photographed_digits_close_their_loops_where_the_ink_does(model):
    """Every hole of the ink (0, 6, 8, 9: 18 holes) is enclosed by the written path, drawn with
    the product's 2 px network pen; without refinement 3 stay open (two 9s and the top of an 8)."""
    closed, total, missed = _closed(model, refine=True)
    assert (closed, total) == (18, 18), missed
    raw_closed, _, raw_missed = _closed(model, refine=False)
    assert raw_closed == 15, raw_missed


def test_photographed_digits_without_loops_get_none(model):
    """Where the ink has no hole (the 1, 2s, 3, 4, 5, 7), the refined path encloses nothing."""
    for e in _photos():
        if not e["holes_page_px"]:
            t = trace_details(PHOTOS / e["file"], model=model)
            assert enclosed_area(t.paths_net[0]) == 0.0, e["file"]
    ring = np.stack(
        [20 + 6 * np.cos(np.linspace(0, 2 * np.pi, 301)), 20 + 8 * np.sin(np.linspace(0, 2 * np.pi, 301))], 1
    )
    assert 100 < enclosed_area(ring) < np.pi * 6 * 8  # the inside of the ring, less the pen's width


def test_refined_paths_lie_on_the_photographed_ink(model):
    """Chamfer distance to the medial axis (network px), the mean over the 21 photographed digits."""
    d = {True: [], False: []}
    for e in _photos():
        for refine in (True, False):
            t = trace_details(PHOTOS / e["file"], refine=refine, model=model)
            d[refine].append(0.5 * sum(chamfer(t.paths_net[0], medial_axis_points(t.digits[0].image))))
    refined, raw = float(np.mean(d[True])), float(np.mean(d[False]))
    assert refined < 0.93 * raw, (refined, raw)  # measured: 0.510 vs 0.574 px


def test_no_refine_on_the_command_line():
    from handwriting.cli import _main_parser

    assert _main_parser().parse_args(["--no-refine", "x.png"]).no_refine is True
    assert _main_parser().parse_args(["x.png"]).no_refine is False


EVAL = ROOT.parent / "shared" / "eval" / "handtraced_eval1000.npz"


@pytest.mark.skipif(not EVAL.exists(), reason="needs ../shared/eval")
def test_shipped_trace_on_traced_digits(model):
    """The shipped figures, on the first 30 traced digits of each class (300): through trace
    without refinement 0.893 px, with it 0.883 px (the whole set: 0.770 -> 0.757 px)."""
    from handwriting.evaluate import Traces, _real_paths, load_traces, paper_measure

    tr = load_traces(EVAL)
    pick = np.concatenate([np.flatnonzero(tr.labels == k)[:30] for k in range(10)])
    sub = Traces(tr.images[pick], tr.labels[pick], [tr.paths[i] for i in pick])
    d = {}
    for mode in ("trace", "trace-norefine"):
        a, b = _real_paths(model, sub, mode, "human")
        d[mode] = float(paper_measure(a, b).mean())
    assert d["trace"] < 0.90 and d["trace"] < d["trace-norefine"] < 0.91, d
