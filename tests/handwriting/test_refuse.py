"""Refusing pictures with no digit in them (handwriting.refuse): noise, shapes, a doodle, a letter
are one error line, exit 2 and no files; real digits pass; --force writes anyway."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from handwriting import pipeline as P
from handwriting.cli import main
from handwriting.errors import NotADigitError
from handwriting.refuse import (
    HEAD_FILE,
    InkFit,
    RefusalHead,
    check_digits,
    head_features,
    ink_fit,
    ink_fits,
    load_head,
)
from handwriting.segment import preprocess_digits

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def fast_setup(pipelines, monkeypatch):
    """``main`` reuses the session's pipeline instead of building one (same behaviour)."""

    class Ready:
        preprocess = staticmethod(P.Pipeline.preprocess)

        def __new__(cls, robot, model=None, **kwargs):
            return pipelines(robot)

    monkeypatch.setattr(P, "Pipeline", Ready)


def _noise() -> np.ndarray:
    return np.clip(np.random.default_rng(0).normal(128, 40, (240, 240)), 0, 255).astype(np.uint8)


def _circle_and_rectangle() -> np.ndarray:
    img = np.full((300, 400), 235, np.uint8)
    cv2.circle(img, (120, 150), 70, 30, 6, cv2.LINE_AA)
    cv2.rectangle(img, (230, 80), (350, 220), 30, 6)
    return img


def _letter(ch: str = "K") -> np.ndarray:
    img = np.full((220, 200), 255, np.uint8)
    cv2.putText(img, ch, (40, 170), cv2.FONT_HERSHEY_SIMPLEX, 5, 0, 6, cv2.LINE_AA)
    return img


def _scribble() -> np.ndarray:
    rng = np.random.default_rng(3)
    img = np.full((300, 300), 255, np.uint8)
    pts = np.cumsum(rng.normal(0, 25, (40, 2)), axis=0) + 150
    cv2.polylines(img, [pts.clip(20, 280).astype(np.int32)], False, 0, 4, cv2.LINE_AA)
    return img


@pytest.mark.parametrize(
    "make, name", [(_noise, "noise"), (_circle_and_rectangle, "shapes"), (_letter, "letter"), (_scribble, "scribble")]
)
def test_a_picture_with_no_digit_is_refused(make, name, fast_setup, tmp_path, capsys):
    f = tmp_path / f"{name}.png"
    Image.fromarray(make()).save(f)
    out = tmp_path / "out"
    assert main([str(f), "--out", str(out), "--no-sim"]) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if "error:" in ln]
    assert len(lines) == 1 and lines[0].startswith("handwrite: error: "), err
    assert "holds no digit" in lines[0] or "nothing digit-like" in lines[0], lines[0]
    assert "--force" in lines[0] or "nothing digit-like" in lines[0]
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == [f.name]


def test_force_writes_anyway(fast_setup, tmp_path, capsys):
    f = tmp_path / "shapes.png"
    Image.fromarray(_circle_and_rectangle()).save(f)
    out = tmp_path / "out"
    assert main([str(f), "--out", str(out), "--no-sim"]) == 2
    assert main([str(f), "--out", str(out), "--no-sim", "--force"]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert len(rep["digits"]) >= 1
    assert sorted(p.name for p in out.iterdir()) == sorted(set(P.OUTPUT_FILES) - {"recording.html"})


@pytest.mark.parametrize("name", ["digit2.png", "digit3.png", "digit7.jpg", "number2026.png"])
def test_the_examples_pass(name, pipelines):
    digits = preprocess_digits(REPO / "examples" / name)
    x = np.stack([d.image for d in digits]).astype(np.float32)
    paths = pipelines("iiwa").model.predict_trajectories(x)
    fits = check_digits(x, paths, [d.ink_bbox for d in digits], name)  # raises when refused
    assert len(fits) == len(digits)
    for fit in fits:  # the network's path lies on the ink: well under a pixel on average
        assert fit.to_ink < 0.8 and fit.to_path < 0.8 and fit.uncovered < 0.1, fit


def test_real_mnist_digits_pass_and_their_fit_is_close(pipelines):
    """200 MNIST test images (seeded): at most 5 refused. The head refuses 0.4 % (tune split) and
    0.8 % (report split) of MNIST test images as they are (fewer photographed or generated
    digits): about 1.2 expected, these 200 give 4; 6 or more happens by chance under 0.5 % of the time."""
    from handwriting.mnist import load_mnist

    mnist = Path("/work/shared/data/mnist")
    if not mnist.is_dir():
        pytest.skip("MNIST not here")
    images, _, _ = load_mnist(mnist, "test")
    pick = images[np.random.default_rng(5).choice(len(images), 200, replace=False)]
    x = np.stack([preprocess_digits(im)[0].image for im in pick]).astype(np.float32)
    paths = pipelines("iiwa").model.predict_trajectories(x)
    fits = ink_fits(x, paths)
    head = load_head()
    prob = head.probability(head_features(x, fits))
    assert int(np.sum(prob < head.threshold)) <= 5
    assert np.median([f.to_ink for f in fits]) < 0.6 and np.median([f.uncovered for f in fits]) < 0.05


def test_ink_fit_measures_how_far_path_and_ink_lie():
    x = np.zeros((40, 40), np.float32)
    cv2.line(x, (20, 8), (20, 31), 1.0, 2)
    on = np.column_stack([np.full(301, 20.5), np.linspace(8.5, 31.5, 301)])
    fit = ink_fit(x, on)
    assert fit.to_ink < 0.5 and fit.to_path < 0.5 and fit.uncovered == 0.0
    off = on + np.array([8.0, 0.0])  # the same stroke 8 px to the right
    fit = ink_fit(x, off)
    assert fit.to_ink == pytest.approx(8.0, abs=0.6) and fit.uncovered == 1.0 and fit.gap > 7
    assert ink_fit(np.zeros((40, 40), np.float32), on) == InkFit(np.inf, np.inf, 1.0, np.inf)


def test_the_shipped_head_loads_and_refuses_with_a_reason(pipelines):
    head = load_head(HEAD_FILE)
    assert 0.0 < head.threshold < 0.5
    info = json.loads(head.info)
    assert info["seeds"] == [0, 1, 2, 3, 4, 5] and head.members == 6 and info["target"] == 0.003
    assert info["tune_sets"] == ["mnist", "examples", "photo"] and "command" in info
    assert HEAD_FILE.stat().st_size < 300_000  # a few hundred kB at most
    digits = preprocess_digits(_letter("K"))
    x = np.stack([d.image for d in digits]).astype(np.float32)
    with pytest.raises(NotADigitError, match="holds no digit: the ink looks like .*digit score"):
        check_digits(x, pipelines("iiwa").model.predict_trajectories(x), [d.ink_bbox for d in digits], "'k.png'")


def test_a_stacked_head_averages_its_networks_logits(pipelines):
    """The shipped head's networks one at a time, on a digit and a letter: their mean logit is the
    stack's; each alone is a different network (the seeds differ); a network alone is a stack of one."""
    head = load_head(HEAD_FILE)
    digits = preprocess_digits(REPO / "examples" / "digit3.png") + preprocess_digits(_letter("K"))
    x = np.stack([d.image for d in digits]).astype(np.float32)
    feats = head_features(x, ink_fits(x, pipelines("iiwa").model.predict_trajectories(x)))
    singles = [RefusalHead({k: v[m] for k, v in head.params.items()}, head.threshold) for m in range(head.members)]
    logits = np.array([h.logit(feats) for h in singles])  # (members, 2)
    assert all(h.members == 1 for h in singles)
    np.testing.assert_allclose(head.logit(feats), logits.mean(axis=0), rtol=1e-6, atol=1e-5)
    assert np.ptp(logits, axis=0).min() > 0.1  # different networks
    assert (logits[:, 0] > 0).all() and (logits[:, 1] < 0).all()  # each: the 3 is a digit, the K is not
    p = head.probability(feats)
    np.testing.assert_allclose(p, 1 / (1 + np.exp(-logits.mean(axis=0))), rtol=1e-5)
    assert p[0] >= head.threshold > p[1]
