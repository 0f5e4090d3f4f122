"""The NumPy forward pass (handwriting.inference) against the torch networks it replaces at run time."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from handwriting import dmp, inference as inf
from handwriting.errors import ImageError, ModelError
from handwriting.models import (
    HandwritingModel,
    ParamScaler,
    build_network,
    default_model_path,
    load_model as load_torch_model,
    save_model,
)


@pytest.fixture(scope="module")
def shipped():
    return inf.load_model(), load_torch_model()


@pytest.fixture(scope="module")
def digits():
    """Preprocessed inputs the shipped model meets: the paper's digits and human-style ones."""
    from handwriting.datasets import make_dataset

    a = make_dataset("s-mnist", per_digit=6, seed=11).images
    b = make_dataset("human", per_digit=6, seed=12).images
    return np.concatenate([a, b]).astype(np.float32)


def test_shipped_npz_is_the_shipped_pt():
    """default.npz is an export of default.pt: fails when a new default.pt ships without
    ``python -m handwriting.inference`` being run again."""
    pt, npz = default_model_path(), inf.default_weights_path()
    with np.load(npz, allow_pickle=False) as z:
        meta = json.loads(str(z["__meta__"]))
        arrays = {k: z[k] for k in z.files if k != "__meta__"}
    assert meta["source"]["sha256"] == inf.file_sha256(pt), "default.npz is stale: run python -m handwriting.inference"
    d = torch.load(pt, map_location="cpu", weights_only=True)
    assert sorted(arrays) == sorted(d["state_dict"])
    for k, v in d["state_dict"].items():
        np.testing.assert_array_equal(arrays[k], v.numpy(), err_msg=k)
        assert arrays[k].dtype == v.numpy().dtype
    for k in ("arch", "arch_kwargs", "scaler", "dmp_config", "styles", "default_style"):
        assert meta[k] == d[k], k


@pytest.fixture(scope="module")
def goal_digits():
    """600 digits for the goal's figure: 300 of the paper's style and 300 human-style ones."""
    from handwriting.datasets import make_dataset

    a = make_dataset("s-mnist", per_digit=30, seed=41).images
    b = make_dataset("human", per_digit=30, seed=42).images
    return np.concatenate([a, b]).astype(np.float32)


@pytest.fixture(scope="module")
def torch64_paths(shipped, goal_digits):
    """The shipped network's arithmetic run by torch in float64: scaled outputs and paths per style."""
    m, t = shipped
    net64 = build_network(t.arch, **t.arch_kwargs).double()
    net64.load_state_dict(t.net.state_dict())
    net64.eval()
    out = {}
    for style in m.styles:
        with torch.no_grad():
            code = torch.full((len(goal_digits),), m.style_index(style))
            ref = net64(torch.from_numpy(goal_digits).double(), code).numpy()
        out[style] = ref, dmp.rollout(t.scaler.unscale(ref)).reshape(len(goal_digits), -1, 2)
    return out


def test_shipped_model_equals_torch_in_float64(shipped, goal_digits, torch64_paths):
    """Issue 13's "outputs equal to 1e-5 px", on 600 digits in both styles: the NumPy paths are
    the torch network's arithmetic (float64) to 1e-10 px (measured 4e-14 px)."""
    m, _ = shipped
    for style in m.styles:
        ref, paths = torch64_paths[style]
        np.testing.assert_allclose(m.predict_scaled(goal_digits, style), ref, rtol=0, atol=1e-12)
        err = np.abs(m.predict_trajectories(goal_digits, style) - paths).max()
        assert err < 1e-10, (style, err)


def test_shipped_model_equals_torch_float32_to_its_rounding(shipped, goal_digits, torch64_paths):
    """Against the shipped torch model run in float32, the paths differ by exactly float32 torch's
    own rounding (its distance from float64 torch, to 1e-10 px): median 3.8e-6 px, 99th percentile
    8.7e-6 px, max 1.8e-5 px over these 600 digits (4 of 1,200 paths over 1e-5 px). Only an
    implementation that repeats torch's float32 sums in torch's order could come closer."""
    m, t = shipped
    for style in m.styles:
        a, b = m.predict_trajectories(goal_digits, style), t.predict_trajectories(goal_digits, style)
        assert a.shape == b.shape == (len(goal_digits), 301, 2)
        gap = np.abs(a - b).max(axis=(1, 2))
        own = np.abs(torch64_paths[style][1] - b).max(axis=(1, 2))
        np.testing.assert_allclose(gap, own, rtol=0, atol=1e-10)
        assert np.median(gap) < 5e-6 and np.quantile(gap, 0.99) < 1e-5 and gap.max() < 3e-5, style
        # the DMP weights run to ~2e4: their float32 rounding is ~1e-2, the paths' ~1e-5 px
        ref = t.predict_dmp(goal_digits, style)
        np.testing.assert_allclose(m.predict_dmp(goal_digits, style), ref, rtol=0, atol=2e-6 * np.abs(ref).max())
    # one image, the default style
    x = goal_digits[0]
    np.testing.assert_allclose(m.predict_trajectories(x), t.predict_trajectories(x), rtol=0, atol=3e-5)
    assert m.predict_dmp(x).shape == (55,)


@pytest.mark.parametrize(
    "arch, kwargs",
    [
        ("cimednet", {"pooling": True, "hidden": (60, 30, 20), "n_styles": 3}),
        ("cimednet", {"pooling": False, "hidden": (30, 20), "activation": "relu"}),
        (
            "cimednet",
            {"pooling": True, "hidden": (40, 20), "conv_activation": "elu", "batchnorm": True, "dropout": 0.2},
        ),
        ("imednet", {"hidden": (50, 40, 20), "activation": "gelu", "dropout": 0.1}),
        ("imednet", {"hidden": (30,), "activation": "silu", "batchnorm": True, "n_styles": 2}),
    ],
)
def test_random_networks_equal_torch(arch, kwargs, tmp_path):
    """Every architecture option the model files may hold, through a file and back."""
    torch.manual_seed(3)
    net = build_network(arch, **kwargs)
    with torch.no_grad():  # batch norm with statistics that are not the identity
        for mod in net.modules():
            if isinstance(mod, torch.nn.BatchNorm1d):
                mod.running_mean.uniform_(-0.5, 0.5)
                mod.running_var.uniform_(0.5, 2.0)
                mod.weight.uniform_(0.5, 1.5)
                mod.bias.uniform_(-0.2, 0.2)
    rng = np.random.default_rng(4)
    n_styles = kwargs.get("n_styles", 0)
    styles = [f"s{i}" for i in range(n_styles)]
    model = HandwritingModel(
        net,
        arch,
        kwargs,
        ParamScaler.fit(rng.normal(size=(20, 55)) * 5),
        dmp.DMPConfig(),
        {},
        styles,
        styles[-1] if styles else None,
    )
    pt = save_model(model, tmp_path / "m.pt")
    npz = inf.export_weights(pt)
    assert npz == tmp_path / "m.npz"
    m = inf.load_model(npz)
    assert m.n_parameters == model.n_parameters and m.styles == styles
    x = rng.random((5, 40, 40)).astype(np.float32)
    net64 = build_network(arch, **kwargs).double()
    net64.load_state_dict(net.state_dict())
    net64.eval()
    for style in styles or [None]:
        k = None if style is None else styles.index(style)
        with torch.no_grad():
            xt = torch.from_numpy(x).double()
            ref = (net64(xt) if k is None else net64(xt, torch.full((5,), k))).numpy()
        np.testing.assert_allclose(m.predict_scaled(x, style), ref, rtol=0, atol=1e-12)
    # a .pt path converts on load (torch) to the same model
    np.testing.assert_array_equal(
        inf.load_model(pt).predict_dmp(x, styles[0] if styles else None),
        m.predict_dmp(x, styles[0] if styles else None),
    )


def test_large_batches_are_chunked(shipped, digits):
    m, _ = shipped
    x = np.concatenate([digits] * 8)[: inf.NumpyNetwork.CHUNK * 2 + 5]
    out = m.predict_scaled(x)
    np.testing.assert_allclose(out[-5:], m.predict_scaled(x[-5:]), rtol=0, atol=1e-13)


@pytest.mark.parametrize("which", [0, 1], ids=["numpy", "torch"])
def test_bad_inputs_and_styles(shipped, which):
    """Both models refuse the same bad batches and styles (one check_images, one style_code)."""
    m = shipped[which]
    with pytest.raises(ImageError, match="shape .*40, 40"):
        m.predict_dmp(np.zeros((2, 28, 28), np.float32))
    bad = np.zeros((1, 40, 40), np.float32)
    bad[0, 3, 3] = np.nan
    with pytest.raises(ImageError, match="NaN"):
        m.predict_dmp(bad)
    with pytest.raises(ModelError, match="unknown style 'cursive'.*paper, human"):
        m.predict_dmp(np.zeros((40, 40), np.float32), "cursive")
    assert m.style_index() == m.styles.index("human")


@pytest.mark.parametrize(
    "styles, default, match",
    [
        (["human"], None, "takes 2 style codes but the model names 1"),
        (["human", "human"], None, "repeat"),
        (["paper", "human"], "cursive", "not one of the model's styles"),
    ],
)
def test_numpy_and_torch_models_check_styles_alike(shipped, styles, default, match):
    """One check (inference.model_styles) for both models: the same refusals, the same default."""
    m, torch_model = shipped
    with pytest.raises(ModelError, match=match):
        inf.NumpyModel(m.net, m.arch, m.arch_kwargs, m.scaler, styles=styles, default_style=default)
    with pytest.raises(ModelError, match=match):
        HandwritingModel(
            torch_model.net, torch_model.arch, {}, torch_model.scaler, styles=styles, default_style=default
        )
    both = [
        cls(net, arch, {}, sc, styles=["paper", "human"]).default_style
        for cls, net, arch, sc in (
            (inf.NumpyModel, m.net, m.arch, m.scaler),
            (HandwritingModel, torch_model.net, torch_model.arch, torch_model.scaler),
        )
    ]
    assert both == ["human", "human"]


def test_weights_file_errors(tmp_path):
    with pytest.raises(ModelError, match="does not exist"):
        inf.load_model(tmp_path / "nope.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(ModelError, match="cannot be read"):
        inf.load_model(junk)
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(3), __meta__=np.array(json.dumps({"format": "something else"})))
    with pytest.raises(ModelError, match="not a handwrite weights file"):
        inf.load_model(other)
    with np.load(inf.default_weights_path()) as z:
        arrays = {k: z[k] for k in z.files}
    del arrays["mlp.0.weight"]
    broken = tmp_path / "broken.npz"
    np.savez(broken, **arrays)
    with pytest.raises(ModelError, match="lack 'mlp.0.weight'"):
        inf.load_model(broken)
    with pytest.raises(ModelError, match="not a regular file"):
        inf.load_model(tmp_path)


def test_export_command(tmp_path, capsys):
    out = tmp_path / "w.npz"
    assert inf.main([str(default_model_path()), str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    x = np.random.default_rng(2).random((3, 40, 40)).astype(np.float32)
    np.testing.assert_array_equal(inf.load_model(out).predict_dmp(x), inf.load_model().predict_dmp(x))
    assert inf.main([str(tmp_path / "missing.pt"), str(out)]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_prediction_imports_no_torch():
    """The shipped model loads lazily (``import handwriting`` imports no torch) and predicts in NumPy."""
    code = (
        "import sys, numpy as np, handwriting; assert 'torch' not in sys.modules, 'torch imported'; "
        "m = handwriting.load_model(); p = m.predict_trajectories(np.zeros((2, 40, 40), np.float32)); "
        "assert 'torch' not in sys.modules, 'torch imported'; print(type(m).__name__, m.arch, p.shape)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["NumpyModel", "cimednet", "(2,", "301,", "2)"]


def test_shipped_dmp_responses_are_the_integrated_ones():
    """dmp_responses.npz holds what the RK4 integration gives for the default configuration (so
    the roll-out is unchanged); other configurations are integrated."""
    r = dmp._integrate_unit_responses(dmp.DEFAULT, dmp.DEFAULT.n_samples, "rk4", substeps=8)
    shipped = dmp._shipped_responses(dmp._responses_key(dmp.DEFAULT, dmp.DEFAULT.n_samples, "rk4"))
    assert shipped is not None, "dmp_responses.npz missing or stale: run python -m handwriting.inference"
    np.testing.assert_allclose(shipped, r, rtol=1e-13, atol=1e-15)
    a, b, c = dmp.response_matrices()
    np.testing.assert_allclose(c, r[:, 2:], rtol=1e-13, atol=1e-15)
    other = dmp.DMPConfig(alpha_z=40.0, beta_z=10.0)
    assert dmp._shipped_responses(dmp._responses_key(other, 301, "rk4")) is None
    assert dmp._shipped_responses(dmp._responses_key(dmp.DEFAULT, 101, "rk4")) is None
    np.testing.assert_allclose(
        dmp.response_matrices(other, 101)[2], dmp._integrate_unit_responses(other, 101, "rk4", 8)[:, 2:], rtol=0, atol=0
    )
