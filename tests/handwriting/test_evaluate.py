"""The paper's DTW measure, test-set evaluation, real handwriting and `handwrite evaluate`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from handwriting import evaluate as ev
from handwriting.cli import main
from handwriting.errors import DatasetError

SHARED = Path(__file__).resolve().parents[3] / "shared"

torch.set_num_threads(1)


# ------------------------------------------------------------------------------------ DTW


@pytest.mark.parametrize("n,m", [(1, 1), (1, 7), (9, 1), (13, 13), (17, 29), (31, 8)])
def test_batched_dtw_equals_reference_exactly(rng, n, m):
    a = rng.normal(size=(6, n, 2)) * 5
    b = rng.normal(size=(6, m, 2)) * 5
    got = ev.dtw_cost(a, b, chunk=4)  # chunks of 4 and 2 pairs
    want = np.array([ev.dtw_cost_reference(x, y) for x, y in zip(a, b)])
    np.testing.assert_array_equal(got, want)


def test_dtw_three_dimensional_points_and_single_pair(rng):
    a, b = rng.normal(size=(12, 3)), rng.normal(size=(20, 3))
    assert ev.dtw_cost(a, b) == ev.dtw_cost_reference(a, b)
    assert isinstance(ev.dtw_cost(a, b), float)


def test_dtw_known_values():
    a = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    assert ev.dtw_cost(a, a) == 0.0
    # A copy shifted by 0.5 px across: the diagonal is the best path, 3 cells of 0.5.
    assert ev.dtw_cost(a, a + [0.0, 0.5]) == pytest.approx(1.5)
    assert ev.paper_measure(a, a + [0.0, 0.5]) == pytest.approx(1.5 / 6)
    # Repeating a point costs nothing extra when it coincides.
    b = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    assert ev.dtw_cost(a, b) == 0.0


def test_paper_measure_is_zero_on_identical_paths_and_symmetric(rng):
    a = np.cumsum(rng.normal(size=(5, 301, 2)), axis=1)
    b = a + rng.normal(scale=0.3, size=a.shape)
    np.testing.assert_array_equal(ev.paper_measure(a, a), np.zeros(5))
    np.testing.assert_allclose(ev.paper_measure(a, b), ev.paper_measure(b, a), rtol=1e-12)
    assert np.all(ev.paper_measure(a, b) > 0)


def test_dtw_rejects_mismatched_batches():
    with pytest.raises(ValueError):
        ev.dtw_cost(np.zeros((2, 5, 2)), np.zeros((3, 5, 2)))
    with pytest.raises(ValueError):
        ev.dtw_cost(np.zeros((2, 0, 2)), np.zeros((2, 5, 2)))


def test_resample_arclength():
    p = np.array([[0.0, 0.0], [0.0, 0.0], [3.0, 0.0], [3.0, 1.0]])  # a repeated point, length 4
    r = ev.resample_arclength(p, 5)
    np.testing.assert_allclose(r, [[0, 0], [1, 0], [2, 0], [3, 0], [3, 1]])
    np.testing.assert_allclose(ev.resample_arclength(np.array([[2.0, 3.0]]), 4), [[2, 3]] * 4)
    with pytest.raises(ValueError):
        ev.resample_arclength(np.zeros((0, 2)))


def test_resampled_equal_spacing_along_a_polyline():
    p = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    r = ev.resample_arclength(p, 301)
    d = np.linalg.norm(np.diff(r, axis=0), axis=1)
    # Chords cut the one corner: equal spacing except the step that crosses it.
    assert np.sum(~np.isclose(d, 20 / 300)) <= 1
    np.testing.assert_allclose(r[[0, 150, -1]], [[0, 0], [10, 0], [10, 10]])


def test_paper_measure_takes_a_batch_in_one_call(rng):
    # The speed is a figure of bench/infer.py ("DTW (paper's measure), N pairs of 301 x 301").
    a = rng.normal(size=(40, 301, 2))
    got = ev.paper_measure(a, a[:, ::-1])
    assert got.shape == (40,) and np.all(got > 0)


# ------------------------------------------------------------------------------------ sets


def test_set_result_and_json_shape(rng):
    vals = rng.random(20)
    labels = np.arange(20) % 10
    r = ev.SetResult.from_values("mb", vals, labels)
    assert r.n == 20 and r.mean == pytest.approx(vals.mean()) and r.std == pytest.approx(vals.std())
    assert r.per_digit[3] == pytest.approx(vals[[3, 13]].mean())
    d = ev.results_json({"mb": r})
    assert set(d["mb"]) >= {"mean", "std", "n", "paper"}
    assert d["mb"]["paper"]["CIMEDNet end-to-end"] == {"mean": 0.36, "std": 0.12}
    assert ev.paper_best("s-mnist") == 0.19 and ev.paper_best("mb") == 0.35


def test_shipped_model_accuracy_on_fixed_seed_set():
    """The shipped model on 100 fresh digits of four sets (seed 1000, never used for training).

    Measured when the model was shipped (docs/results.md): s-mnist 0.115, awgn-9.5 0.167,
    rc-awgn 0.205 px in the paper style, human 0.202 px in the human style (worst digit 8: 0.50;
    the model before it: 0.115, 0.162, 0.198, 0.193, 0.41).
    The limits leave a margin of about 30 % and stay well below the paper's best (0.19, 1.02,
    1.93 px); a clean-only model fails the noisy limits (awgn-9.5 ~0.5-1.8 px). The style code
    matters: the human digits in the paper style score 0.83 px (the 0s 2.9 px: the paper's zeros
    start at their rightmost point), the s-MNIST digits in the human style 0.64 px.
    """
    import handwriting

    model = handwriting.load_model()
    assert model.styles == ["paper", "human"] and model.default_style == "human"
    res = ev.evaluate_model(
        model, variants=["s-mnist", "awgn-9.5", "rc-awgn", "human"], per_digit=10, seed=ev.DEFAULT_EVAL_SEED
    )
    assert all(r.n == 100 for r in res.values())
    assert {k: r.style for k, r in res.items()} == {
        "s-mnist": "paper",
        "awgn-9.5": "paper",
        "rc-awgn": "paper",
        "human": "human",
    }
    assert res["s-mnist"].mean < 0.15, res["s-mnist"].mean
    assert res["awgn-9.5"].mean < 0.21, res["awgn-9.5"].mean
    assert res["rc-awgn"].mean < 0.26, res["rc-awgn"].mean
    assert res["human"].mean < 0.26, res["human"].mean
    # Every digit is drawn well, not just most of them.
    assert max(res["s-mnist"].per_digit.values()) < 0.2, res["s-mnist"].per_digit
    assert max(res["human"].per_digit.values()) < 0.55, res["human"].per_digit
    swapped = ev.evaluate_model(model, variants=["human"], per_digit=10, seed=ev.DEFAULT_EVAL_SEED, style="paper")[
        "human"
    ]
    assert swapped.mean > 2.5 * res["human"].mean and swapped.per_digit[0] > 1.5, swapped.per_digit


MNIST = Path(__file__).resolve().parents[3] / "shared" / "data" / "mnist"


@pytest.mark.skipif(not (MNIST / "t10k-images-idx3-ubyte.gz").exists(), reason="needs ../shared/data/mnist")
def test_shipped_model_follows_the_ink_of_real_digits():
    """Real MNIST test images (no pen paths; not the traced evaluation images): the predicted path
    against the ink's medial axis (the ink loss's distance). Measured on the first 200: 0.499 px
    mean, worst digit 0.90 px; the model before the ink loss: 0.949 and 1.50 px."""
    import handwriting
    from handwriting.mnist import load_mnist
    from handwriting.train import ink_targets, model_ink_distances

    imgs, labels, _ = load_mnist(MNIST, "test")
    x, pts, mask, skipped = ink_targets(imgs[:200])
    assert skipped == 0
    d = model_ink_distances(handwriting.load_model(), x, pts, mask)
    per = [float(d[labels[:200] == k].mean()) for k in range(10)]
    assert d.mean() < 0.65, d.mean()
    assert max(per) < 1.1, per


# ------------------------------------------------------------------------------------ real


def _traces_file(tmp_path, rng, n=6):
    """A small traced-digit file: straight strokes drawn into 28 x 28 images."""
    images = np.zeros((n, 28, 28), np.uint8)
    points, offsets = [], [0]
    for i in range(n):
        x = 8 + i
        images[i, 5:23, x] = 255
        k = int(rng.integers(5, 30))
        pts = np.stack([np.full(k, x + 0.5), np.linspace(5.5, 22.5, k)], axis=1)
        points.append(pts)
        offsets.append(offsets[-1] + k)
    path = tmp_path / "traces.npz"
    np.savez(
        path,
        images=images,
        labels=np.arange(n, dtype=np.uint8) % 10,
        offsets=np.array(offsets, np.int64),
        points=np.concatenate(points).astype(np.float32),
        mnist_index=np.arange(n, dtype=np.int32),
    )
    return path


def test_load_traces_and_errors(tmp_path, rng):
    tr = ev.load_traces(_traces_file(tmp_path, rng))
    assert tr.images.shape == (6, 28, 28) and len(tr.paths) == 6 and tr.paths[0].shape[1] == 2
    with pytest.raises(DatasetError, match="does not exist"):
        ev.load_traces(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    np.savez(bad, images=np.zeros((2, 28, 28), np.uint8), labels=np.zeros(2))
    with pytest.raises(DatasetError, match="lacks the field"):
        ev.load_traces(bad)
    (tmp_path / "junk.npz").write_bytes(b"junk")
    with pytest.raises(DatasetError, match="cannot be read"):
        ev.load_traces(tmp_path / "junk.npz")


class _OracleModel:
    """Predicts, for a padded 40 x 40 image, the vertical line through its ink (network px)."""

    def predict_trajectories(self, x):
        out = []
        for img in x:
            ys, xs = np.nonzero(img > 0.5)
            cx = xs.mean() + 0.5
            out.append(np.stack([np.full(301, cx), np.linspace(ys.min() + 0.5, ys.max() + 0.5, 301)], axis=1))
        return np.stack(out)


def test_evaluate_real_maps_padding_back_to_mnist_pixels(tmp_path, rng):
    res = ev.evaluate_real(_OracleModel(), _traces_file(tmp_path, rng), mode="pad")
    assert res.n == 6 and res.name == "handtraced-pad" and res.mode == "pad" and res.style is None
    assert res.mean < 1e-9  # the oracle's line, moved back by 6 px, is the trace itself
    pre = ev.evaluate_real(_OracleModel(), _traces_file(tmp_path, rng))  # the product's path by default
    assert pre.name == "handtraced" and pre.mode == "preprocess"
    with pytest.raises(DatasetError, match="choose from preprocess, pad, trace, trace-norefine"):
        ev.evaluate_real(_OracleModel(), _traces_file(tmp_path, rng), mode="crop")


class _StyledOracle(_OracleModel):
    """The oracle with style codes: remembers the style of every call; the "human" style draws
    the line upside down (its DTW cost against the trace is then far from zero)."""

    styles = ["paper", "human"]
    default_style = "human"

    def __init__(self) -> None:
        self.asked: list[str | None] = []

    def predict_trajectories(self, x, style=None):
        self.asked.append(style)
        out = super().predict_trajectories(x)
        return out[:, ::-1] if (style or self.default_style) == "human" else out


def test_each_row_uses_its_style(tmp_path, rng):
    m = _StyledOracle()
    assert ev.set_style(m, real=False) == "paper" and ev.set_style(m, real=True) == "human"
    assert ev.set_style(_OracleModel(), real=True) is None
    traces = _traces_file(tmp_path, rng)
    real = ev.evaluate_real(m, traces, mode="pad")
    assert m.asked == ["human"] and real.style == "human" and real.mean > 3.0
    forced = ev.evaluate_real(m, traces, mode="pad", style="paper")
    assert m.asked[-1] == "paper" and forced.style == "paper" and forced.mean < 1e-9
    d = ev.results_json({real.name: real})[real.name]
    assert d["style"] == "human" and d["mode"] == "pad" and "paper" not in d

    class _Sets(_StyledOracle):
        def predict_trajectories(self, x, style=None):
            self.asked.append(style)
            return np.full((len(x), 301, 2), 20.0)

    s = _Sets()
    res = ev.evaluate_model(s, variants=["s-mnist", "mb"], per_digit=1, seed=3)
    assert s.asked == ["paper", "paper"] and {r.style for r in res.values()} == {"paper"}
    assert ev.results_json(res)["mb"]["style"] == "paper"
    ev.evaluate_model(s, variants=["mb"], per_digit=1, seed=3, style="human")
    assert s.asked[-1] == "human"
    human = ev.evaluate_model(s, variants=["human"], per_digit=1, seed=3)["human"]  # the human set: human style
    assert (
        s.asked[-1] == "human" and human.style == "human" and "paper" not in ev.results_json({"human": human})["human"]
    )
    with pytest.raises(DatasetError, match="choose from s-mnist, awgn-19.0, awgn-9.5, mb, rc-awgn, human"):
        ev.evaluate_model(s, variants=["cursive"])


@pytest.mark.skipif(not (SHARED / "eval" / "handtraced_eval1000.npz").exists(), reason="needs ../shared/eval")
def test_real_file_vertical_line_baseline():
    """The issue's scale: a vertical line through the ink's centre scores 2.1 px."""
    tr = ev.load_traces(SHARED / "eval" / "handtraced_eval1000.npz")
    a, b = [], []
    for img, p in zip(tr.images, tr.paths):
        ys, xs = np.nonzero(img > 127)
        line = np.array([[xs.mean() + 0.5, ys.min() + 0.5], [xs.mean() + 0.5, ys.max() + 0.5]])
        a.append(ev.resample_arclength(line))
        b.append(ev.resample_arclength(p))
    assert ev.paper_measure(np.stack(a), np.stack(b)).mean() == pytest.approx(2.10, abs=0.02)


# ------------------------------------------------------------------------------------ CLI


def test_cli_evaluate_json(capsys):
    assert main(["evaluate", "--per-digit", "2", "--sets", "s-mnist,mb", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert list(d) == ["s-mnist", "mb"]
    for v in d.values():
        assert v["n"] == 20 and v["mean"] > 0 and v["std"] >= 0 and "paper" in v


def test_cli_evaluate_real_and_figure(tmp_path, rng, capsys):
    fig = tmp_path / "fig.png"
    traces = _traces_file(tmp_path, rng)
    rc = main(["evaluate", "--per-digit", "1", "--sets", "s-mnist", "--real", str(traces), "--figure", str(fig)])
    out = capsys.readouterr().out
    # the default rows: through handwriting.trace, with and without refinement
    assert rc == 0 and "real handwriting (trace, style human, refined" in out and "0.19 +- 0.08" in out
    assert "real handwriting (trace-norefine, style human, MNIST px)" in out
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.png", "traces.npz"]


def test_cli_evaluate_json_says_which_style_and_mode_each_row_used(tmp_path, rng, capsys):
    traces = _traces_file(tmp_path, rng)
    assert (
        main(["evaluate", "--per-digit", "1", "--sets", "mb", "--real", str(traces), "--real-mode", "both", "--json"])
        == 0
    )
    d = json.loads(capsys.readouterr().out)
    assert list(d) == ["mb", "handtraced", "handtraced-pad"]
    assert d["mb"]["style"] == "paper" and "mode" not in d["mb"]
    assert (d["handtraced"]["style"], d["handtraced"]["mode"]) == ("human", "preprocess")
    assert (d["handtraced-pad"]["style"], d["handtraced-pad"]["mode"]) == ("human", "pad")
    assert main(["evaluate", "--per-digit", "1", "--sets", "mb", "--style", "human", "--json"]) == 0
    forced = json.loads(capsys.readouterr().out)["mb"]
    assert forced["style"] == "human" and forced["mean"] > d["mb"]["mean"]


def test_cli_evaluate_style_errors(tmp_path, capsys, rng):
    from handwriting.models import HandwritingModel, ParamScaler, build_network, save_model

    assert main(["evaluate", "--sets", "mb", "--style", "cursive"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown style 'cursive' (choose from paper, human)" in err[0]
    p = np.zeros((4, 55))
    p[:, :50] = rng.normal(0, 100, (4, 50))
    p[:, 50] = 3.0
    p[:, 51:] = rng.uniform(5, 35, (4, 4))
    plain = HandwritingModel(build_network("cimednet"), "cimednet", {}, ParamScaler.fit(p))
    save_model(plain, tmp_path / "plain.pt")
    assert main(["evaluate", "--model", str(tmp_path / "plain.pt"), "--sets", "mb", "--style", "paper"]) == 2
    assert "no style codes" in capsys.readouterr().err
    # without --style a model without styles is evaluated as it is; the rows say so
    assert main(["evaluate", "--model", str(tmp_path / "plain.pt"), "--per-digit", "1", "--sets", "mb", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["mb"]["style"] is None


@pytest.mark.parametrize(
    "args,text",
    [
        (["--model", "/nonexistent/m.pt"], "does not exist"),
        (["--real", "/nonexistent/t.npz"], "does not exist"),
        (["--sets", "s-mnist,foo"], "unknown test set"),
        (["--per-digit", "0"], "positive integer"),
        (["--figure", "/nonexistent-dir/f.png"], "does not exist"),
    ],
)
def test_cli_evaluate_errors(capsys, args, text):
    assert main(["evaluate", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("handwrite: error:") and text in err[0]


def test_cli_evaluate_record_stores_metrics_without_touching_weights(tmp_path, capsys, rng):
    import shutil

    import handwriting
    from handwriting.models import default_model_path

    path = tmp_path / "m.pt"
    shutil.copy(default_model_path(), path)
    assert main(["evaluate", "--model", str(path), "--per-digit", "1", "--sets", "mb", "--record", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    m, ref = handwriting.load_model(path), handwriting.load_model()
    stored = m.info["metrics"]["evaluation"]["results"]["mb"]
    assert stored["n"] == 10 and stored["mean"] == pytest.approx(printed["mb"]["mean"], abs=1e-4)
    x = rng.random((3, 40, 40)).astype(np.float32)
    np.testing.assert_array_equal(m.predict_dmp(x), ref.predict_dmp(x))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.pt"]


def test_real_trace_rows_go_through_handwriting_trace(tmp_path, rng):
    """The trace rows are handwriting.trace's paths, refined or not, in MNIST pixels."""
    import handwriting
    from handwriting.models import load_model

    model = load_model()
    path = _traces_file(tmp_path, rng, n=3)
    tr = ev.load_traces(path)
    res = {m: ev.evaluate_real(model, path, mode=m) for m in ("trace", "trace-norefine", "preprocess")}
    assert res["trace"].name == "handtraced-trace" and res["trace"].refined and res["trace"].mode == "trace"
    assert res["trace-norefine"].name == "handtraced-trace-norefine" and not res["trace-norefine"].refined
    # one digit per image: without refinement trace is the network on preprocess's input
    assert res["trace-norefine"].mean == pytest.approx(res["preprocess"].mean, abs=1e-6)  # (float32 batches)
    direct = [ev.resample_arclength(handwriting.trace(img, model=model)[0]) for img in tr.images]
    truth = [ev.resample_arclength(p) for p in tr.paths]
    assert res["trace"].values == pytest.approx(ev.paper_measure(np.stack(direct), np.stack(truth)), abs=1e-6)
    d = ev.results_json({"x": res["trace"]})["x"]
    assert d["refined"] is True and d["mode"] == "trace"
    # the CLI's default pair from one pass of the product: the same rows as two passes
    both = ev.evaluate_real_traced(model, path)
    assert list(both) == ["handtraced-trace", "handtraced-trace-norefine"]
    for mode, row in zip(("trace", "trace-norefine"), both.values()):
        assert np.array_equal(row.values, res[mode].values) and row.mode == mode
        assert ev.results_json({"x": row}) == ev.results_json({"x": res[mode]})


def test_worst_real_figure(tmp_path, rng):
    from handwriting.models import load_model
    from handwriting.real_figure import draw_worst, worst_paths

    data = worst_paths(load_model(), _traces_file(tmp_path, rng, n=4), n=3)
    assert len(data["worst"]) == 3 and data["d_before"].shape == (4,)
    assert data["d_before"][data["worst"]].min() >= np.delete(data["d_before"], data["worst"]).max()
    out = draw_worst(data, tmp_path / "w.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_refinement_on_the_synthetic_sets():
    """--refine on fixed-seed sets (20 per digit, seed 1000): the human set 0.194 -> 0.190 px,
    s-MNIST (paper style) 0.1144 -> 0.1150 px; every row says it was refined."""
    from handwriting.models import load_model

    m = load_model()
    for v, limit in (("human", 0.20), ("s-mnist", 0.125)):
        raw = ev.evaluate_model(m, variants=[v], per_digit=20, seed=1000)[v]
        ref = ev.evaluate_model(m, variants=[v], per_digit=20, seed=1000, refine=True)[v]
        assert ref.refined and not raw.refined
        assert ref.mean < limit and ref.mean < raw.mean + 0.002, (v, raw.mean, ref.mean)


def test_set_style_of_the_numpy_model_needs_no_torch():
    """real_figure asks set_style of the NumPy model: the style names come from the torch-free
    handwriting.trained_model (importing torch for them cost ~3 s)."""
    import subprocess
    import sys

    code = (
        "import sys, handwriting, handwriting.evaluate as e; m = handwriting.load_model(); "
        "print(e.set_style(m, real=True), e.set_style(m, real=False, variant='s-mnist'), "
        "e.set_style(m, real=False, variant=e.HUMAN_SET)); assert 'torch' not in sys.modules, 'torch imported'"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["human", "paper", "human"]
