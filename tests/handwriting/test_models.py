"""Networks, parameter scaling and model files (handwriting.models)."""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch

from handwriting import dmp
from handwriting.errors import ImageError, ModelError
from handwriting.models import (
    CIMEDNet,
    HandwritingModel,
    IMEDNet,
    ParamScaler,
    build_network,
    count_parameters,
    load_model,
    save_model,
)

torch.set_num_threads(1)

ARCHS = [
    ("imednet", {}, 6_381_299),
    ("cimednet", {"pooling": True}, 720_779),
    ("cimednet", {"pooling": False}, 12_420_779),
]


@pytest.mark.parametrize("arch,kwargs,n_params", ARCHS, ids=["imednet", "cimednet-pooled", "cimednet-unpooled"])
def test_shapes_and_parameter_counts(arch, kwargs, n_params):
    torch.manual_seed(0)
    net = build_network(arch, **kwargs)
    assert count_parameters(net) == n_params
    out = net(torch.rand(3, 40, 40))
    assert out.shape == (3, 54)
    assert net(torch.rand(2, 1, 40, 40)).shape == (2, 54)
    # Xavier-uniform weights and zero biases (the authors' initialisation).
    lin = [m for m in net.modules() if isinstance(m, torch.nn.Linear)]
    net.requires_grad_(False)
    assert all(float(m.bias.abs().max()) == 0.0 for m in lin)
    fan = lin[0].in_features + lin[0].out_features
    assert float(lin[0].weight.abs().max()) <= np.sqrt(6.0 / fan) + 1e-7


def test_wrong_input_shape_is_refused():
    net = CIMEDNet()
    with pytest.raises(ImageError, match=r"\(N, 40, 40\)"):
        net(torch.rand(2, 28, 28))


def test_unknown_architecture_and_activation():
    with pytest.raises(ModelError, match="choose from imednet, cimednet"):
        build_network("resnet")
    with pytest.raises(ModelError, match="unknown activation"):
        IMEDNet(activation="swish2")


def test_pooled_encoder_features():
    net = CIMEDNet(pooling=True)
    assert net.encoder.n_features == 980
    assert CIMEDNet(pooling=False).encoder.n_features == 20480
    assert net.encoder.conv_activation == "relu"
    assert CIMEDNet(pooling=False).encoder.conv_activation == "none"


def test_load_conv_from_classifier_state():
    from handwriting.mnist import DigitClassifier

    torch.manual_seed(1)
    clf = DigitClassifier()
    net = CIMEDNet()
    net.load_conv_from(clf.state_dict())
    assert torch.equal(net.encoder.conv1.weight, clf.conv1.weight)
    assert torch.equal(net.encoder.conv2.bias, clf.conv2.bias)
    with pytest.raises(ModelError, match="lacks"):
        net.load_conv_from({"conv1.weight": clf.conv1.weight})


def _params(rng, n=64):
    p = np.zeros((n, 55))
    p[:, :50] = rng.normal(0, 300, (n, 50))
    p[:, 50] = 3.0
    p[:, 51:] = rng.uniform(5, 35, (n, 4))
    return p


def test_scaler_round_trip_and_range(rng):
    p = _params(rng)
    sc = ParamScaler.fit(p)
    s = sc.scale(p)
    assert s.shape == (64, 54)
    assert s.min() == pytest.approx(-1.0) and s.max() == pytest.approx(1.0)
    # Weights share one min/max: only one weight column reaches -1, one reaches +1.
    assert np.isclose(s[:, :50].min(), -1) and np.isclose(s[:, :50].max(), 1)
    for col in range(50, 54):  # goal and start each scaled on their own
        assert np.isclose(s[:, col].min(), -1) and np.isclose(s[:, col].max(), 1)
    np.testing.assert_allclose(sc.unscale(s), p, rtol=0, atol=1e-9)
    t = sc.unscale_torch(torch.tensor(s))
    np.testing.assert_allclose(t.numpy(), p, atol=1e-9)
    back = ParamScaler.from_dict(sc.to_dict())
    np.testing.assert_array_equal(back.lo, sc.lo)


def test_scaler_constant_column_does_not_divide_by_zero(rng):
    p = _params(rng)
    p[:, 51] = 20.0
    sc = ParamScaler.fit(p)
    assert np.all(np.isfinite(sc.scale(p)))
    np.testing.assert_allclose(sc.unscale(sc.scale(p)), p, atol=1e-9)


def _model(rng, arch="cimednet", **kw) -> HandwritingModel:
    torch.manual_seed(2)
    net = build_network(arch, **kw)
    return HandwritingModel(
        net, arch, kw, ParamScaler.fit(_params(rng)), dmp.DMPConfig(), {"note": "test", "data": {"n": 3}}
    )


@pytest.mark.parametrize("arch,kw", [("imednet", {}), ("cimednet", {"pooling": True})])
def test_save_load_round_trip_identical_predictions(tmp_path, rng, arch, kw):
    m = _model(rng, arch, **kw)
    x = rng.random((5, 40, 40)).astype(np.float32)
    path = save_model(m, tmp_path / "m.pt")
    assert [p.name for p in tmp_path.iterdir()] == ["m.pt"]  # no temporary file left behind
    d = torch.load(path, weights_only=True)  # plain content
    assert d["arch"] == arch and d["dmp_config"]["alpha_z"] == 48.0 and len(d["scaler"]["lo"]) == 54
    m2 = load_model(path)
    np.testing.assert_array_equal(m2.predict_dmp(x), m.predict_dmp(x))
    assert m2.info["note"] == "test" and m2.arch_kwargs == kw
    traj = m2.predict_trajectories(x)
    assert traj.shape == (5, 301, 2)
    np.testing.assert_allclose(traj, dmp.rollout(m.predict_dmp(x)), atol=1e-12)
    p = m2.predict_dmp(x)
    assert p.shape == (5, 55) and np.all(p[:, 50] == 3.0)
    # One image in, one result out.
    assert m2.predict_dmp(x[0]).shape == (55,)
    assert m2.predict_trajectories(x[0]).shape == (301, 2)
    assert os.stat(path).st_mode & 0o044  # readable by others, like any file


def test_load_model_errors(tmp_path):
    with pytest.raises(ModelError, match="does not exist") as ei:
        load_model(tmp_path / "nope.pt")
    assert ei.value.exit_code == 2
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a torch file at all")
    with pytest.raises(ModelError, match="cannot be read"):
        load_model(junk)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, other)
    with pytest.raises(ModelError, match="not a handwrite model"):
        load_model(other)
    with pytest.raises(ModelError, match="not a regular file"):
        load_model(tmp_path)


def test_load_model_reports_inconsistent_state(tmp_path, rng):
    m = _model(rng)
    d = m.to_file_dict()
    d["state_dict"].pop("mlp.0.weight")
    torch.save(d, tmp_path / "broken.pt")
    with pytest.raises(ModelError, match="malformed"):
        load_model(tmp_path / "broken.pt")


def test_save_model_to_folder_is_refused(tmp_path, rng):
    with pytest.raises(ModelError, match="folder"):
        save_model(_model(rng), tmp_path)


# ------------------------------------------------------------------------------------ style codes


@pytest.mark.parametrize(
    "arch,kwargs,n_params,width",
    [("imednet", {}, 6_381_299, 1500), ("cimednet", {"pooling": True}, 720_779, 600)],
    ids=["imednet", "cimednet"],
)
def test_style_code_adds_one_input_per_style(arch, kwargs, n_params, width):
    torch.manual_seed(0)
    plain = build_network(arch, **kwargs)
    styled = build_network(arch, n_styles=2, **kwargs)
    assert count_parameters(styled) == n_params + 2 * width  # only the first layer grows
    assert styled.mlp[0].in_features == plain.mlp[0].in_features + 2
    # n_styles = 0 is the original architecture: same tensors, same shapes
    assert {k: v.shape for k, v in plain.state_dict().items()} == {
        k: v.shape for k, v in build_network(arch, n_styles=0, **kwargs).state_dict().items()
    }
    x = torch.rand(4, 40, 40)
    idx = torch.tensor([0, 1, 1, 0])
    with torch.no_grad():
        by_index = styled(x, idx)
        by_onehot = styled(x, torch.nn.functional.one_hot(idx, 2).float())
        swapped = styled(x, 1 - idx)
    torch.testing.assert_close(by_index, by_onehot)
    assert by_index.shape == (4, 54)
    assert float((by_index - swapped).abs().min(dim=1).values.min()) > 0  # the code changes every output row


def test_style_code_errors():
    styled, plain = CIMEDNet(n_styles=2), CIMEDNet()
    x = torch.rand(3, 40, 40)
    with pytest.raises(ModelError, match="takes a style code"):
        styled(x)
    with pytest.raises(ModelError, match="no style input"):
        plain(x, torch.zeros(3, dtype=torch.long))
    with pytest.raises(ModelError, match="out of range"):
        styled(x, torch.tensor([0, 2, 1]))
    with pytest.raises(ModelError, match="3 style codes"):
        styled(x, torch.tensor([0, 1]))
    with pytest.raises(ModelError, match="integers"):
        styled(x, torch.tensor([0.0, 1.0, 1.0]))
    with pytest.raises(ModelError, match="n_styles"):
        CIMEDNet(n_styles=-1)


def _styled_model(rng, styles=("paper", "human"), default=None) -> HandwritingModel:
    torch.manual_seed(3)
    kw = {"pooling": True, "n_styles": len(styles)}
    return HandwritingModel(
        build_network("cimednet", **kw),
        "cimednet",
        kw,
        ParamScaler.fit(_params(rng)),
        dmp.DMPConfig(),
        {},
        list(styles),
        default,
    )


def test_model_styles_default_and_refusals(rng):
    m = _styled_model(rng)
    assert m.styles == ["paper", "human"] and m.default_style == "human"  # what users' images need
    x = rng.random((4, 40, 40)).astype(np.float32)
    human, paper = m.predict_dmp(x, "human"), m.predict_dmp(x, "paper")
    np.testing.assert_array_equal(m.predict_dmp(x), human)
    assert np.abs(human - paper).max() > 1e-3
    np.testing.assert_allclose(m.predict_trajectories(x[0], "paper"), dmp.rollout(paper[0]), atol=1e-4)
    with pytest.raises(ModelError, match=r"unknown style 'cursive' \(choose from paper, human\)"):
        m.predict_dmp(x, "cursive")
    with pytest.raises(ModelError, match="unknown style 3"):
        m.predict_dmp(x, 3)  # a batch size given where the style goes
    plain = _model(rng)
    assert plain.styles == [] and plain.default_style is None
    np.testing.assert_array_equal(plain.predict_dmp(x, None), plain.predict_dmp(x))
    with pytest.raises(ModelError, match="no style codes"):
        plain.predict_dmp(x, "human")
    assert _styled_model(rng, default="paper").default_style == "paper"
    assert _styled_model(rng, styles=("paper",)).default_style == "paper"
    with pytest.raises(ModelError, match="takes 2 style codes but the model names 1"):
        HandwritingModel(
            CIMEDNet(n_styles=2), "cimednet", {"n_styles": 2}, ParamScaler.fit(_params(rng)), styles=["human"]
        )
    with pytest.raises(ModelError, match="not one of the model's styles"):
        _styled_model(rng, default="cursive")
    with pytest.raises(ModelError, match="repeat"):
        _styled_model(rng, styles=("human", "human"))
    with pytest.raises(ModelError, match="no default style"):
        HandwritingModel(CIMEDNet(), "cimednet", {}, ParamScaler.fit(_params(rng)), default_style="human")


def test_styled_model_file_round_trip_and_old_files_unchanged(tmp_path, rng):
    m = _styled_model(rng, default="paper")
    x = rng.random((3, 40, 40)).astype(np.float32)
    m2 = load_model(save_model(m, tmp_path / "styled.pt"))
    assert m2.styles == ["paper", "human"] and m2.default_style == "paper"
    for s in ("paper", "human"):
        np.testing.assert_array_equal(m2.predict_dmp(x, s), m.predict_dmp(x, s))
    d = torch.load(tmp_path / "styled.pt", weights_only=True)
    assert d["version"] == 2 and d["styles"] == ["paper", "human"] and d["arch_kwargs"]["n_styles"] == 2
    # A model without styles writes the file it always wrote: version 1, no style keys.
    plain = _model(rng).to_file_dict()
    assert plain["version"] == 1 and "styles" not in plain and "default_style" not in plain
    assert "n_styles" not in plain["arch_kwargs"]
    # A file naming more styles than its network has is refused with the file's name.
    d["styles"] = ["paper", "human", "other"]
    torch.save(d, tmp_path / "bad.pt")
    with pytest.raises(ModelError, match="bad.pt.*3 styles"):
        load_model(tmp_path / "bad.pt")
