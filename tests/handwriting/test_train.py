"""Training, resuming, augmentation, MNIST reading and pre-training, `handwrite train`."""

from __future__ import annotations

import gzip
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from handwriting import mnist
from handwriting.cli import main
from handwriting.errors import DatasetError, ModelError
from handwriting.models import load_model
from handwriting.training import AUGMENTATIONS, GenSpec, TrainConfig, augment_batch, train

torch.set_num_threads(1)
SHARED = Path(__file__).resolve().parents[3] / "shared"


def _cfg(**kw) -> TrainConfig:
    base = dict(
        arch="cimednet",
        gen=[GenSpec(per_digit=12, seed=3)],
        pretrain="none",
        epochs=4,
        patience=50,
        batch_size=16,
        lr=2e-3,
        warmup_epochs=0.5,
        threads=1,
    )
    base.update(kw)
    return TrainConfig(**base)


# ------------------------------------------------------------------------------------ training


@pytest.mark.parametrize(
    "arch,pooling,loss",
    [
        ("cimednet", True, "trajectory"),
        ("imednet", True, "both"),
        ("cimednet", True, "params"),
        ("cimednet", False, "trajectory"),
    ],
    ids=["cimednet-trajectory", "imednet-both", "cimednet-params", "cimednet-unpooled"],
)
def test_short_training_reduces_the_error(tmp_path, arch, pooling, loss):
    hidden = [64, 20, 35] if arch == "imednet" else None
    cfg = _cfg(arch=arch, pooling=pooling, loss=loss, hidden=hidden, epochs=8, lr=3e-3 if pooling else 1e-3)
    res = train(cfg, run_dir=tmp_path, progress=False, log=lambda s: None)
    first, last = res.history[0], res.history[-1]
    # A network that learns nothing stays at the error of its first epoch (~5-8 px here).
    assert last["train_loss"] < 0.7 * first["train_loss"], (first, last)
    assert res.best_val_px < 0.85 * first["val_px"]
    assert res.best_val_px == min(h["val_px"] for h in res.history)
    assert res.model.info["training"]["best_epoch"] == res.best_epoch
    assert (tmp_path / "checkpoint.pt").is_file() and len((tmp_path / "log.jsonl").read_text().splitlines()) == 8


def test_training_is_deterministic(tmp_path):
    a = train(_cfg(epochs=2), run_dir=tmp_path / "a", progress=False, log=lambda s: None)
    b = train(_cfg(epochs=2), run_dir=tmp_path / "b", progress=False, log=lambda s: None)
    assert [h["val_px"] for h in a.history] == [h["val_px"] for h in b.history]


def test_resume_continues_exactly(tmp_path):
    cfg = _cfg(epochs=4, augment=["saltpepper", "awgn"], dropout=0.1)
    full = train(cfg, run_dir=tmp_path / "full", progress=False, log=lambda s: None)
    run = tmp_path / "killed"

    def interrupt_after_epoch_2(msg: str) -> None:
        if msg.startswith("epoch 2/"):
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(cfg, run_dir=run, progress=False, log=interrupt_after_epoch_2, log_every=1)
    assert torch.load(run / "checkpoint.pt", weights_only=True)["epoch"] == 2
    resumed = train(cfg, run_dir=run, resume=True, progress=False, log=lambda s: None)
    assert [h["epoch"] for h in resumed.history] == [1, 2, 3, 4]
    assert [h["val_px"] for h in resumed.history] == pytest.approx([h["val_px"] for h in full.history], rel=1e-5)
    for k, v in full.model.net.state_dict().items():
        torch.testing.assert_close(resumed.model.net.state_dict()[k], v, rtol=1e-5, atol=1e-6)


def test_resume_errors(tmp_path):
    with pytest.raises(ModelError, match="no checkpoint"):
        train(_cfg(), run_dir=tmp_path / "none", resume=True, progress=False, log=lambda s: None)
    train(_cfg(epochs=1), run_dir=tmp_path / "r", progress=False, log=lambda s: None)
    with pytest.raises(ModelError, match="other settings.*arch"):
        train(_cfg(arch="imednet", epochs=2), run_dir=tmp_path / "r", resume=True, progress=False, log=lambda s: None)


def test_fine_tuning_starts_from_the_model_file(tmp_path, capsys):
    from handwriting.models import save_model

    base = train(_cfg(epochs=4), run_dir=tmp_path / "base", progress=False, log=lambda s: None)
    f = save_model(base.model, tmp_path / "base.pt")
    # zero epochs of learning (lr tiny): the first validation equals the base model's best
    tuned = train(
        _cfg(epochs=1, lr=1e-12, warmup_epochs=0.0, gen=[GenSpec(per_digit=12, seed=3)], init_model=str(f)),
        run_dir=tmp_path / "tuned",
        progress=False,
        log=lambda s: None,
    )
    assert tuned.history[0]["val_px"] == pytest.approx(base.best_val_px, rel=1e-4)
    fresh = train(
        _cfg(epochs=1, lr=1e-12, warmup_epochs=0.0), run_dir=tmp_path / "fresh", progress=False, log=lambda s: None
    )
    assert fresh.history[0]["val_px"] > 1.3 * base.best_val_px  # an untrained network is far worse
    assert tuned.model.scaler.to_dict() == base.model.scaler.to_dict()
    assert tuned.model.info["pretraining"]["initialised_from"] == "base.pt"
    # new data, further training: better than the start on the new validation split
    more = train(
        _cfg(epochs=3, gen=[GenSpec(per_digit=12, seed=4)], init_model=str(f)),
        run_dir=tmp_path / "more",
        progress=False,
        log=lambda s: None,
    )
    assert more.history[-1]["val_px"] < 0.95 * more.history[0]["val_px"]  # measured 4.66 -> 4.12 px
    with pytest.raises(ModelError, match="other settings.*hidden"):
        train(
            _cfg(epochs=1, hidden=[100, 20, 35], init_model=str(f)),
            run_dir=tmp_path / "x",
            progress=False,
            log=lambda s: None,
        )
    with pytest.raises(ModelError, match="does not exist"):
        train(
            _cfg(epochs=1, init_model=str(tmp_path / "nope.pt")),
            run_dir=tmp_path / "y",
            progress=False,
            log=lambda s: None,
        )
    assert main(["train", "--out", str(tmp_path / "z.pt"), "--init", str(tmp_path / "nope.pt")]) == ModelError.exit_code
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"handwrite: error: model file to start from {str(tmp_path / 'nope.pt')!r} does not exist"]


def test_arclength_resampling_matches_numpy_and_has_gradients(rng):
    from handwriting.evaluate import resample_arclength
    from handwriting.training import resample_arclength_torch

    paths = np.cumsum(rng.normal(size=(5, 301, 2)), axis=1)
    paths[0, 100:110] = paths[0, 100]  # a pause: repeated points
    paths[1, :, 0] = np.linspace(0, 1, 301) ** 3  # uneven speed along a straight line
    paths[1, :, 1] = 0.0
    out = resample_arclength_torch(torch.tensor(paths), 201).numpy()
    ref = np.stack([resample_arclength(p, 201) for p in paths])
    np.testing.assert_allclose(out, ref, atol=1e-4)
    np.testing.assert_allclose(out[1, :, 0], np.linspace(0, 1, 201), atol=5e-4)  # even spacing, whatever the timing
    x = torch.tensor(np.cumsum(rng.normal(size=(2, 12, 2)), axis=1), requires_grad=True)
    assert torch.autograd.gradcheck(lambda t: resample_arclength_torch(t, 9), (x,), eps=1e-6, atol=1e-4)


def test_path_loss_trains_and_validates_by_arc_length(tmp_path):
    from handwriting.training import load_training_data
    from handwriting.training.losses import _path_distance

    res = train(_cfg(loss="path", epochs=6, lr=3e-3), run_dir=tmp_path, progress=False, log=lambda s: None)
    assert res.best_val_px < 0.85 * res.history[0]["val_px"]
    assert res.model.info["metrics"]["val_distance"] == "paths resampled by arc length"
    # the validation figure is the arc-length distance of the best model's roll-outs
    data = load_training_data(_cfg(loss="path"))
    va = data.val_idx
    roll = torch.from_numpy(res.model.predict_trajectories(data.images[va])).double()
    d = _path_distance(roll, torch.from_numpy(data.trajectories[va]).double()).mean().item()
    assert d == pytest.approx(res.best_val_px, rel=1e-3)


def test_frozen_convolutions_stay_fixed(tmp_path):
    from handwriting.models import CIMEDNet

    torch.manual_seed(0)
    ref = CIMEDNet()  # the same seed gives the same initial weights as in train()
    res = train(_cfg(epochs=2, freeze_conv=True, seed=0), run_dir=tmp_path, progress=False, log=lambda s: None)
    net = res.model.net
    assert torch.equal(net.encoder.conv1.weight, ref.encoder.conv1.weight)
    assert not torch.equal(net.mlp[0].weight, ref.mlp[0].weight)


def test_pretraining_on_synthetic_digits_is_recorded(tmp_path):
    res = train(
        _cfg(epochs=1, pretrain="auto", pretrain_epochs=1), run_dir=tmp_path, progress=False, log=lambda s: None
    )
    pre = res.model.info["pretraining"]
    assert pre["source"] == "synthetic" and 0.0 <= pre["test_accuracy"] <= 1.0
    assert (tmp_path / "classifier.pt").is_file()
    d = mnist.load_classifier_file(tmp_path / "classifier.pt")
    torch.testing.assert_close(res.model.net.encoder.conv1.weight.shape, d["state_dict"]["conv1.weight"].shape)


# ------------------------------------------------------------------------------------ augmentation


def test_augmentations_are_seeded_and_leave_the_input(rng):
    x = torch.zeros(8, 40, 40)
    x[:, 10:30, 18:22] = 1.0
    keep = x.clone()
    a = augment_batch(x, AUGMENTATIONS, torch.Generator().manual_seed(5), 1.0)
    b = augment_batch(x, AUGMENTATIONS, torch.Generator().manual_seed(5), 1.0)
    assert torch.equal(a, b) and torch.equal(x, keep)
    assert a.shape == x.shape and not torch.equal(a, x)
    assert torch.equal(augment_batch(x, AUGMENTATIONS, torch.Generator().manual_seed(5), 0.0), x)


def test_fast_max_filters_equal_torchs_bit_for_bit():
    """The augmentation's 3 x 3 max filter and the CIMEDNet's 2 x 2 max-pooling against
    nn.functional.max_pool2d: values, and the pooling's gradient, bit for bit (ties everywhere:
    values on a coarse grid, a blank corner, -inf)."""
    from torch import nn

    from handwriting.models import _MaxPool2
    from handwriting.training.augment import _max3x3

    g = torch.Generator().manual_seed(3)
    # 254 wide: the widest whose index offset in a window (up to w + 1) fits a byte; 256: it no longer does
    shapes = [(7, 1, 40, 40), (5, 10, 36, 36), (5, 20, 14, 14), (2, 3, 6, 8), (2, 2, 4, 254), (2, 2, 4, 256)]
    for shape in shapes:
        x = torch.randint(0, 4, shape, generator=g).float() * 0.25 - 0.5
        x[0, 0, :4, :4] = 0.0
        x[-1, -1, :2, :2] = -math.inf
        ref = nn.functional.max_pool2d(x, 3, stride=1, padding=1)
        assert torch.equal(_max3x3(x).view(torch.int32), ref.view(torch.int32))
        grad_out = torch.randn(*shape[:2], shape[2] // 2, shape[3] // 2, generator=g)
        got, want = [], []
        for pool, out in ((_MaxPool2.apply, got), (lambda t: nn.functional.max_pool2d(t, 2), want)):
            xr = x.clone().requires_grad_(True)
            y = pool(xr)
            y.backward(grad_out)
            out += [y.detach().view(torch.int32), xr.grad.view(torch.int32)]
        assert torch.equal(got[0], want[0]) and torch.equal(got[1], want[1])
        assert torch.equal(_MaxPool2.apply(x).view(torch.int32), got[0])  # no gradient: no indices
    with pytest.raises(ValueError, match="even"):
        _MaxPool2.apply(torch.zeros(1, 1, 5, 6))


def test_shipped_network_forward_equals_the_stock_layers_bit_for_bit(monkeypatch):
    """The shipped CIMEDNet's outputs, every style, through _FirstConv and _MaxPool2 against the
    same weights through conv2d and max_pool2d (blank images too: ties in every pooling window)."""
    from torch import nn

    from handwriting.models import ConvEncoder

    net = load_model().net.eval()
    assert isinstance(net.encoder, ConvEncoder) and net.encoder.pooling
    x = torch.rand(9, 1, 40, 40, generator=torch.Generator().manual_seed(6))
    x[:2] = 0.0
    codes = torch.arange(9) % net.n_styles if net.n_styles else None

    def stock(self, t):
        for conv in (self.conv1, self.conv2):
            t = self.act(nn.functional.max_pool2d(conv(t), 2))
        return t.flatten(1)

    with torch.no_grad():
        fast = net(x, codes)
        with monkeypatch.context() as m:
            m.setattr(ConvEncoder, "forward", stock)
            want = net(x, codes)
    assert not torch.equal(fast[0], fast[2])
    assert torch.equal(fast.view(torch.int32), want.view(torch.int32))


def test_first_convolution_gradient_is_conv2d_s_to_float_rounding():
    """The CIMEDNet's first convolution: conv2d's forward bit for bit; its weight and bias
    gradients (summed in another order) as close to a float64 computation as conv2d's own."""
    from torch import nn

    from handwriting.models import _FirstConv

    g = torch.Generator().manual_seed(4)
    conv = nn.Conv2d(1, 10, 5)
    x, grad_out = torch.rand(64, 1, 40, 40, generator=g), torch.randn(64, 10, 36, 36, generator=g)
    ref = nn.Conv2d(1, 10, 5).double()
    ref.load_state_dict(conv.state_dict())
    ref(x.double()).backward(grad_out.double())
    stock = nn.Conv2d(1, 10, 5)  # conv2d's own float32 gradients
    stock.load_state_dict(conv.state_dict())
    stock(x).backward(grad_out)
    y = _FirstConv.apply(x, conv.weight, conv.bias)
    assert torch.equal(y, conv(x))
    conv.zero_grad()
    y.backward(grad_out)
    for name in ("weight", "bias"):
        want = getattr(ref, name).grad
        err = [float((getattr(c, name).grad.double() - want).abs().max() / want.abs().max()) for c in (conv, stock)]
        assert err[0] < 2e-5 and err[0] <= 2 * err[1], (name, err)  # here 7.2e-6 / 6.2e-6, 1.4e-7 / 5.4e-6
    xr = x.clone().requires_grad_(True)  # an input with a gradient gets conv2d's
    _FirstConv.apply(xr, conv.weight, conv.bias).backward(grad_out)
    xc = x.clone().requires_grad_(True)
    conv(xc).backward(grad_out)
    assert torch.equal(xr.grad, xc.grad)


def test_single_augmentations_do_what_they_say():
    x = torch.zeros(64, 40, 40)
    x[:, 10:30, 19:21] = 1.0
    g = lambda: torch.Generator().manual_seed(1)  # noqa: E731
    noisy = augment_batch(x, ["awgn"], g(), 1.0)
    assert 0.1 < float((noisy - x).std()) < 0.35
    low = augment_batch(x, ["contrast"], g(), 1.0)
    assert float(low.amax(dim=(1, 2)).max()) <= 1.0 and float(low.amax(dim=(1, 2)).min()) < 0.6
    thick = augment_batch(x, ["stroke"], g(), 1.0)
    assert float((thick > 0.3).float().sum()) > float((x > 0.3).float().sum())
    blur = augment_batch(x, ["blur"], g(), 1.0)
    assert torch.allclose(blur.sum(dim=(1, 2)), x.sum(dim=(1, 2)), rtol=0.05)  # kernels keep the ink
    sp = augment_batch(x, ["saltpepper"], g(), 1.0)
    assert torch.equal(sp[:, :10], x[:, :10])  # background untouched
    assert float((sp[:, 10:30, 19:21] == 0).float().mean()) > 0.0


def test_gen_spec_parse():
    g = GenSpec.parse("per_digit=5, seed=7, width=1.5, width_jitter=0.4, antialias=true")
    assert g.per_digit == 5 and g.seed == 7 and g.style == {"width": 1.5, "width_jitter": 0.4, "antialias": True}
    for bad in ("per_digit=x", "colour=red", "width=0.5,width_jitter=0.9", "oops"):
        with pytest.raises(DatasetError):
            GenSpec.parse(bad)


def test_config_validation():
    with pytest.raises(ModelError, match="choose from"):
        TrainConfig(augment=["rotate"])
    with pytest.raises(ModelError, match="unknown loss"):
        TrainConfig(loss="huber")
    cfg = _cfg(augment=["awgn"])
    assert TrainConfig.from_dict(cfg.to_dict()) == cfg


# ------------------------------------------------------------------------------------ MNIST


def _write_idx(path: Path, arr: np.ndarray, code: int = 0x08, gz: bool = True) -> None:
    head = bytes([0, 0, code, arr.ndim]) + b"".join(int(s).to_bytes(4, "big") for s in arr.shape)
    data = head + arr.astype(">u1" if code == 0x08 else ">i4").tobytes()
    if gz:
        path.write_bytes(gzip.compress(data))
    else:
        path.write_bytes(data)


def test_read_idx_plain_and_gzip(tmp_path, rng):
    a = rng.integers(0, 256, (7, 28, 28)).astype(np.uint8)
    _write_idx(tmp_path / "a.gz", a)
    _write_idx(tmp_path / "b", a, gz=False)
    np.testing.assert_array_equal(mnist.read_idx(tmp_path / "a.gz"), a)
    np.testing.assert_array_equal(mnist.read_idx(tmp_path / "b"), a)
    i32 = rng.integers(-5, 5, (4,)).astype(np.int32)
    _write_idx(tmp_path / "c", i32, code=0x0C, gz=False)
    np.testing.assert_array_equal(mnist.read_idx(tmp_path / "c"), i32)


def test_read_idx_errors(tmp_path):
    (tmp_path / "bad").write_bytes(b"\x01\x02\x08\x01")
    with pytest.raises(DatasetError, match="magic"):
        mnist.read_idx(tmp_path / "bad")
    (tmp_path / "short").write_bytes(bytes([0, 0, 8, 1]) + (10).to_bytes(4, "big") + b"\x00" * 3)
    with pytest.raises(DatasetError, match="header says 10"):
        mnist.read_idx(tmp_path / "short")
    with pytest.raises(DatasetError, match="does not exist"):
        mnist.read_idx(tmp_path / "none")


def test_load_mnist_excludes_evaluation_indices(tmp_path, rng):
    n = 41000
    imgs = np.zeros((n, 28, 28), np.uint8)
    imgs[:, 0, 0] = np.arange(n) % 251
    _write_idx(tmp_path / "train-images-idx3-ubyte.gz", imgs)
    _write_idx(tmp_path / "train-labels-idx1-ubyte.gz", (np.arange(n) % 10).astype(np.uint8))
    x, y, idx = mnist.load_mnist(tmp_path, "train")
    assert not np.any(mnist.excluded_train_mask(n)[idx])
    assert len(idx) == n - 1000 - 1002 - 300 - 10165
    np.testing.assert_array_equal(x[:, 0, 0], idx % 251)
    with pytest.raises(DatasetError, match="no t10k-images"):
        mnist.load_mnist(tmp_path, "test")


@pytest.mark.skipif(not (SHARED / "eval" / "handtraced_eval1000.npz").exists(), reason="needs ../shared/eval")
def test_exclusion_covers_the_evaluation_file():
    idx = np.load(SHARED / "eval" / "handtraced_eval1000.npz")["mnist_index"]
    assert mnist.excluded_train_mask(60000)[idx].all()


def test_pad_to_40():
    x = np.full((2, 28, 28), 255, np.uint8)
    p = mnist.pad_to_40(x)
    assert p.shape == (2, 40, 40) and p.dtype == np.float32
    assert p[:, 6:34, 6:34].min() == 1.0 and p.sum() == 2 * 28 * 28


# ------------------------------------------------------------------------------------ CLI


def _train_quickly(tmp_path: Path, out: Path, *args: str, epochs: int = 1) -> int:
    """``handwrite train`` with ``args``: a few epochs, no pre-training, small batches, 1 thread."""
    return main(
        ["train", "--out", str(out), "--run-dir", str(tmp_path / "run"), *args, "--epochs", str(epochs)]
        + ["--no-pretrain", "--batch-size", "16", "--threads", "1"]
    )


def test_cli_train_writes_a_loadable_model(tmp_path, capsys):
    out = tmp_path / "m.pt"
    rc = _train_quickly(tmp_path, out, "--gen", "per_digit=6,seed=1", epochs=2)
    assert rc == 0, capsys.readouterr().err
    m = load_model(out)
    assert m.info["data"]["sources"][0]["generated"] == "s-mnist" and m.info["training"]["epochs_run"] == 2
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize(
    "make,args,text",
    [
        (None, ["--data", "{tmp}/missing.npz"], "does not exist"),
        ("junk", ["--data", "{tmp}/junk.npz"], "not a readable .npz"),
        (None, ["--lr", "-1"], "positive number"),
        (None, ["--augment", "rotate"], "unknown augmentation"),
        (None, ["--resume", "--run-dir", "{tmp}/norun"], "no checkpoint"),
        (None, ["--mnist", "{tmp}/nomnist"], "does not exist"),
        (None, ["--gen", "per_digit=2,colour=red"], "unknown key"),
    ],
)
def test_cli_train_errors(tmp_path, capsys, make, args, text):
    if make == "junk":
        (tmp_path / "junk.npz").write_bytes(b"garbage")
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    rc = main(
        [
            "train",
            "--out",
            str(tmp_path / "m.pt"),
            "--epochs",
            "1",
            "--no-pretrain",
            "--gen",
            "per_digit=2,seed=0",
            *args,
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert err[-1].startswith("handwrite: error:") and text in err[-1]
    assert sum(line.startswith("handwrite: error:") for line in err) == 1
    assert not (tmp_path / "m.pt").exists()


def test_model_from_checkpoint_is_the_best_model(tmp_path, rng):
    from handwriting.training import model_from_checkpoint

    res = train(_cfg(epochs=3), run_dir=tmp_path, progress=False, log=lambda s: None)
    m = model_from_checkpoint(tmp_path / "checkpoint.pt")
    x = rng.random((4, 40, 40)).astype(np.float32)
    np.testing.assert_array_equal(m.predict_dmp(x), res.model.predict_dmp(x))
    assert m.info["checkpoint"]["best_epoch"] == res.best_epoch
    with pytest.raises(ModelError, match="does not exist"):
        model_from_checkpoint(tmp_path / "none.pt")


def test_conv_learning_rate_scale(tmp_path):
    train(
        _cfg(epochs=1, conv_lr_scale=0.1, schedule="constant", warmup_epochs=0),
        run_dir=tmp_path,
        progress=False,
        log=lambda s: None,
    )
    groups = torch.load(tmp_path / "checkpoint.pt", weights_only=True)["optimizer"]["param_groups"]
    assert len(groups) == 2 and len(groups[1]["params"]) == 4  # conv1/conv2 weight and bias
    assert groups[1]["lr"] == pytest.approx(0.1 * groups[0]["lr"])
    with pytest.raises(ModelError, match="conv_lr_scale"):
        _cfg(conv_lr_scale=0.0)


@pytest.mark.parametrize("optimizer", ["adamw", "adam"])
def test_optimizer_multi_tensor_update_equals_the_per_parameter_loop(optimizer):
    """make_optimizer's foreach update gives the weights torch's per-parameter loop gives, bit for
    bit, over steps with weight decay and two learning rates (conv_lr_scale)."""
    from handwriting.models import CIMEDNet
    from handwriting.training.network import make_optimizer

    torch.manual_seed(0)
    cfg = _cfg(optimizer=optimizer, conv_lr_scale=0.5, weight_decay=1e-3)
    nets = [CIMEDNet(n_styles=2), CIMEDNet(n_styles=2)]
    nets[1].load_state_dict(nets[0].state_dict())
    start = [p.detach().clone() for p in nets[0].parameters()]
    fast, loop = make_optimizer(cfg, nets[0]), make_optimizer(cfg, nets[1])
    assert len(fast.param_groups) == 2 and all(g["foreach"] is True for g in fast.param_groups)
    for g in loop.param_groups:
        g["foreach"] = False  # torch's per-parameter update
    gen = torch.Generator().manual_seed(1)
    for _ in range(5):
        for a, b in zip(nets[0].parameters(), nets[1].parameters()):
            a.grad = torch.randn(a.shape, generator=gen) * 1e-2
            b.grad = a.grad.clone()
        fast.step()
        loop.step()
    assert all(not torch.equal(a, s) for a, s in zip(nets[0].parameters(), start))
    for a, b in zip(nets[0].parameters(), nets[1].parameters()):
        assert torch.equal(a, b)


# ------------------------------------------------------------------------------------ styles


def _styled_cfg(**kw) -> TrainConfig:
    gens = [GenSpec(per_digit=12, seed=3), GenSpec.parse("variant=human,per_digit=12,seed=4,augment=0.3")]
    return _cfg(gen=gens, **kw)


def test_gen_spec_parse_human():
    g = GenSpec.parse("variant=human, per_digit=5, seed=7, augment=0.3, workers=2, width_px=2.5:4, taper=0.2")
    assert (g.variant, g.per_digit, g.seed, g.augment, g.workers, g.code) == ("human", 5, 7, 0.3, 2, "human")
    assert g.style == {"width_px": (2.5, 4.0), "taper": 0.2}
    assert g.generator_style().width_px == (2.5, 4.0)
    assert GenSpec.parse("per_digit=5").code == "paper"
    # workers changes nothing in the data: not part of the spec's identity or its record
    assert g == GenSpec.parse("variant=human,per_digit=5,seed=7,augment=0.3,width_px=2.5:4,taper=0.2")
    assert GenSpec.from_dict(g.to_dict()) == g and "workers" not in g.to_dict()
    for bad, text in [
        ("variant=cursive", "unknown variant"),
        ("per_digit=5,augment=0.3", "variant=human only"),
        ("variant=human,augment=2", "augment must be in"),
        ("variant=human,width=1.5", "unknown key 'width'"),
        ("variant=human,width_px=3", "low:high"),
        ("variant=human,width_px=5:2", "width_px"),
    ]:
        with pytest.raises(DatasetError, match=text):
            GenSpec.parse(bad)


def test_style_resolution():
    assert _cfg().resolve_styles(["paper", "paper"]) == ([], None)  # one convention: the old network
    assert _cfg().resolve_styles(["human", "paper"]) == (["paper", "human"], "human")
    assert _cfg(default_style="paper").resolve_styles(["human", "paper"]) == (["paper", "human"], "paper")
    assert _cfg(styles=["human"]).resolve_styles(["human"]) == (["human"], "human")
    assert _cfg(styles=[]).resolve_styles(["human", "paper"]) == ([], None)  # pooled blindly, on request
    with pytest.raises(ModelError, match="leave out.*human"):
        _cfg(styles=["paper"]).resolve_styles(["human", "paper"])
    with pytest.raises(ModelError, match="not one of the styles"):
        _cfg(styles=["paper"], default_style="human").resolve_styles(["paper"])
    with pytest.raises(ModelError, match="unknown style 'cursive'"):
        _cfg(styles=["cursive"])
    with pytest.raises(ModelError, match="repeats"):
        _cfg(augment_styles=["paper", "paper"])


def test_training_with_two_styles(tmp_path, rng):
    from handwriting.training import model_from_checkpoint

    res = train(_styled_cfg(epochs=3), run_dir=tmp_path, progress=False, log=lambda s: None)
    m = res.model
    assert m.styles == ["paper", "human"] and m.default_style == "human" and m.arch_kwargs["n_styles"] == 2
    assert [s["style_code"] for s in m.info["data"]["sources"]] == ["paper", "human"]
    for h in res.history:  # early stopping watches the unweighted mean of the two styles
        by = h["val_px_by_style"]
        assert set(by) == {"paper", "human"} and h["val_px"] == pytest.approx(0.5 * (by["paper"] + by["human"]))
    assert m.info["metrics"]["val_mean_point_distance_px_by_style"] == {
        k: round(v, 5) for k, v in res.history[res.best_epoch - 1]["val_px_by_style"].items()
    }
    x = rng.random((4, 40, 40)).astype(np.float32)
    assert np.abs(m.predict_dmp(x, "paper") - m.predict_dmp(x, "human")).max() > 1e-3
    ck = model_from_checkpoint(tmp_path / "checkpoint.pt")
    assert ck.styles == m.styles and ck.default_style == m.default_style
    np.testing.assert_array_equal(ck.predict_dmp(x, "paper"), m.predict_dmp(x, "paper"))
    # the same pool without style codes: the original network
    blind = train(_styled_cfg(epochs=1, styles=[]), run_dir=tmp_path / "blind", progress=False, log=lambda s: None)
    assert blind.model.styles == [] and "n_styles" not in blind.model.arch_kwargs


def test_augment_styles_leave_other_samples_alone(tmp_path):
    # Augmentation restricted to a style the pool lacks changes nothing; on the pool's style it does.
    kw = dict(epochs=2, augment=["awgn", "saltpepper"], aug_prob=1.0)
    none = train(_cfg(epochs=2), run_dir=tmp_path / "a", progress=False, log=lambda s: None)
    other = train(_cfg(augment_styles=["human"], **kw), run_dir=tmp_path / "b", progress=False, log=lambda s: None)
    own = train(_cfg(augment_styles=["paper"], **kw), run_dir=tmp_path / "c", progress=False, log=lambda s: None)
    assert [h["train_loss"] for h in other.history] == [h["train_loss"] for h in none.history]
    assert [h["train_loss"] for h in own.history] != [h["train_loss"] for h in none.history]


def test_cli_train_with_human_data_and_styles(tmp_path, capsys):
    from handwriting.datasets import make_dataset, save_dataset

    save_dataset(make_dataset("human", per_digit=4, seed=9), tmp_path / "human.npz")
    out = tmp_path / "m.pt"
    data = ["--gen", "per_digit=4,seed=1", "--data", str(tmp_path / "human.npz")]
    styles = ["--default-style", "paper", "--augment", "awgn", "--augment-styles", "paper"]
    rc = _train_quickly(tmp_path, out, *data, *styles)
    assert rc == 0, capsys.readouterr().err
    m = load_model(out)
    assert m.styles == ["paper", "human"] and m.default_style == "paper"
    assert m.info["styles"]["augment_styles"] == ["paper"]
    assert "styles paper, human, default paper" in capsys.readouterr().out
    rc = main(
        [
            "train",
            "--out",
            str(tmp_path / "n.pt"),
            "--data",
            str(tmp_path / "human.npz"),
            "--styles",
            "paper",
            "--epochs",
            "1",
            "--no-pretrain",
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and err[-1].startswith("handwrite: error:") and "leave out" in err[-1]
    assert not (tmp_path / "n.pt").exists()


# ------------------------------------------------------------------------------------ ink loss


def test_ink_distance_matches_a_direct_computation(rng):
    from handwriting.evaluate import resample_arclength
    from handwriting.training import ink_distance

    paths = np.cumsum(rng.normal(size=(3, 50, 2)), axis=1)
    pts = rng.normal(size=(3, 30, 2)) * 4
    mask = np.ones((3, 30), bool)
    mask[1, 20:] = False
    pts[1, 20:] = 1e3  # padding far away must not count
    got = ink_distance(torch.tensor(paths), torch.tensor(pts), torch.tensor(mask)).numpy()
    for b in range(3):
        p = resample_arclength(paths[b], 50)
        q = pts[b][mask[b]]
        d = np.sqrt(((p[:, None] - q[None]) ** 2).sum(-1))
        assert got[b] == pytest.approx(0.5 * (d.min(1).mean() + d.min(0).mean()), abs=1e-5)
    # blind to direction and timing: the reversed path scores the same
    rev = ink_distance(torch.tensor(paths[:, ::-1].copy()), torch.tensor(pts), torch.tensor(mask)).numpy()
    np.testing.assert_allclose(rev, got, atol=1e-6)
    # a path scored against its own (resampled) points: zero but for the smoothing; finite gradients
    x = torch.tensor(paths[:1], requires_grad=True)
    own = torch.tensor(resample_arclength(paths[0], 50)[None])
    d0 = ink_distance(x, own, torch.ones(1, 50, dtype=torch.bool))
    assert float(d0.detach()) < 2e-3
    d0.sum().backward()
    assert torch.isfinite(x.grad).all()


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_ink_distance_nearest_pairs_equal_the_dense_reference(rng, dtype):
    """The default ink distance (nearest pairs found without gradient) against the dense
    formulation it replaced: values bit for bit, gradients to float rounding (a batch not a
    multiple of the block size, ragged padding, ties; in float64 ink points 1e-8 px off the
    path, whose squared distances round to either side of 0: those clamped to 0 pass no
    gradient, as the dense clamp's. In float32 such pairs are left out: there the dense
    gradient, 2 g p - 2 g q, loses to cancellation what the nearest-pair one, 2 g (p - q), keeps)."""
    from handwriting.training import ink_distance, resample_arclength_torch

    b, t, k = 11, 301, 90
    paths = (np.cumsum(rng.normal(scale=0.3, size=(b, t, 2)), axis=1) + 20).astype(dtype)
    pts = (rng.random((b, k, 2)) * 30 + 5).astype(dtype)
    count = rng.integers(50, k - 10, b)
    mask = np.arange(k)[None] < count[:, None]  # ragged padding: the last 10 columns are padding in every row
    mask[3, 5] = False  # a hole inside a row too
    pts[~mask] = 0.0
    pts[0, 1] = pts[0, 0]  # two equal ink points: a tie for every path point
    paths[2, 150:] = paths[2, 150]  # a path standing still: equal path points, ties the other way
    if dtype == np.float64:
        pts[1, :40] = resample_arclength_torch(torch.tensor(paths[1:2]), t)[0, :280:7].numpy() + 1e-8
    got, want = [], []
    for dense, out in ((False, got), (True, want)):
        x = torch.tensor(paths, requires_grad=True)
        d = ink_distance(x, torch.tensor(pts), torch.tensor(mask), dense=dense)
        (d * torch.arange(1.0, b + 1, dtype=x.dtype)).sum().backward()
        out += [d.detach(), x.grad]
    assert torch.equal(got[0], want[0])
    scale = want[1].abs().amax(dim=(1, 2))  # each path's largest gradient entry
    assert bool((scale > 0).all())
    assert float(((got[1] - want[1]).abs().amax(dim=(1, 2)) / scale).max()) <= 1e-6


def _fake_mnist(folder: Path, n_test: int = 40) -> None:
    """MNIST-like IDX files whose usable training images (indices >= 1000) are synthetic digits."""
    import cv2

    from handwriting.datasets import make_dataset

    folder.mkdir()
    ds = make_dataset("human", per_digit=8, seed=77)
    small = np.stack([cv2.resize(x, (28, 28), interpolation=cv2.INTER_AREA) for x in ds.images])
    small = (np.clip(small, 0, 1) * 255).astype(np.uint8)
    train_imgs = np.zeros((1000 + 60, 28, 28), np.uint8)  # indices 0-999 are excluded anyway
    train_imgs[1000:] = small[:60]
    _write_idx(folder / "train-images-idx3-ubyte.gz", train_imgs)
    _write_idx(folder / "train-labels-idx1-ubyte.gz", (np.arange(len(train_imgs)) % 10).astype(np.uint8))
    _write_idx(folder / "t10k-images-idx3-ubyte.gz", small[-n_test:])
    _write_idx(folder / "t10k-labels-idx1-ubyte.gz", ds.labels[-n_test:].astype(np.uint8))


def test_training_with_the_ink_loss(tmp_path):
    from handwriting.training import load_ink_data

    _fake_mnist(tmp_path / "mnist")
    kw = dict(ink_mnist=str(tmp_path / "mnist"), ink_count=50, ink_val_count=20, ink_batch=8)
    ink = load_ink_data(_cfg(**kw))
    assert ink.images.shape == (50, 40, 40) and ink.val_images.shape == (20, 40, 40)
    assert ink.points.shape[0] == 50 and ink.mask.any(axis=1).all()
    assert load_ink_data(_cfg(**kw)).fingerprint == ink.fingerprint  # the same seed, the same images
    res = train(_cfg(epochs=6, lr=3e-3, **kw), run_dir=tmp_path / "run", progress=False, log=lambda s: None)
    h = res.history
    assert all("val_ink_px" in r for r in h)
    for r in h:  # the early-stopping figure: the mean of the style's distance and the ink distance
        assert r["val_px"] == pytest.approx(0.5 * (r["val_px_by_style"]["paper"] + r["val_ink_px"]))
    assert min(r["val_ink_px"] for r in h) < 0.8 * h[0]["val_ink_px"], [r["val_ink_px"] for r in h]
    info = res.model.info
    assert info["data"]["ink"]["mnist_train_images"] == 50
    assert info["metrics"]["val_ink_px"] == pytest.approx(
        next(r["val_ink_px"] for r in h if r["epoch"] == res.best_epoch), abs=1e-5
    )
    # a resumed run must use the same real images
    with pytest.raises(ModelError, match="other settings.*ink_count"):
        train(
            _cfg(epochs=7, lr=3e-3, **{**kw, "ink_count": 40}),
            run_dir=tmp_path / "run",
            resume=True,
            progress=False,
            log=lambda s: None,
        )
    # the real images are read in the human style: a model without it cannot take them
    with pytest.raises(ModelError, match="'human' style"):
        train(_cfg(epochs=1, styles=["paper"], **kw), run_dir=tmp_path / "p", progress=False, log=lambda s: None)
    with pytest.raises(ModelError, match="ink_weight"):
        _cfg(ink_weight=0.0)


def test_cli_train_ink_folder_missing(tmp_path, capsys):
    rc = main(["train", "--out", str(tmp_path / "m.pt"), "--ink-mnist", str(tmp_path / "nomnist")])
    assert rc == DatasetError.exit_code
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not exist" in err[0]
    assert not (tmp_path / "m.pt").exists()


def test_training_keeps_freed_memory_in_glibcs_heap():
    """glibc's malloc takes the thresholds (32 MiB blocks from the heap, 1 GiB kept) that spare a
    training step the kernel's fresh zeroed pages; another C library: nothing to set."""
    import platform

    from handwriting.training.loop import keep_freed_memory

    assert keep_freed_memory() is (platform.libc_ver()[0] == "glibc")
