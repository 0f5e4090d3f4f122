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
    return HandwritingModel(net, arch, kw, ParamScaler.fit(_params(rng)), dmp.DMPConfig(), {"note": "test", "data": {"n": 3}})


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


def test_predict_refuses_bad_batches(rng):
    m = _model(rng)
    with pytest.raises(ImageError, match="40, 40"):
        m.predict_dmp(np.zeros((2, 28, 28), np.float32))
    bad = np.zeros((1, 40, 40), np.float32)
    bad[0, 0, 0] = np.nan
    with pytest.raises(ImageError, match="NaN"):
        m.predict_dmp(bad)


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


def test_shipped_model_loads_lazily():
    import subprocess
    import sys

    code = (
        "import sys, handwriting; assert 'torch' not in sys.modules; "
        "m = handwriting.load_model(); import numpy as np; "
        "print(m.arch, m.predict_trajectories(np.zeros((2, 40, 40), np.float32)).shape)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["cimednet", "(2,", "301,", "2)"]
