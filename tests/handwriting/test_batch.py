"""`handwrite batch`: inputs, names, bad usage, and a real batch on a local Ray (--no-sim)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from handwriting import batch
from handwriting.cli import main

pytest.importorskip("ray")  # the test extra installs it; CI runs these


def _digits(folder: Path, n: int, seed: int = 11) -> list[Path]:
    """``n`` generated human-style digits as 160 x 160 dark-on-light PNGs."""
    from handwriting.datasets import make_dataset

    folder.mkdir(parents=True, exist_ok=True)
    ds = make_dataset("human", per_digit=max(1, -(-n // 10)), seed=seed)
    out = []
    for i, (x, lab) in enumerate(zip(ds.images[:n], ds.labels[:n])):
        img = cv2.resize((255 - np.clip(x, 0, 1) * 255).astype(np.uint8), (160, 160), interpolation=cv2.INTER_CUBIC)
        p = folder / f"d{i:02d}_{lab}.png"
        cv2.imwrite(str(p), img)
        out.append(p)
    return out


def _one_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("handwrite: error: "), err
    return err[0]


# ------------------------------------------------------------------------------------ inputs


def test_inputs_names_and_collisions(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    for p in (a / "x.png", a / "y.jpg", a / "notes.txt", b / "x.png", b / "X.tif"):
        p.write_bytes(b"")
    imgs = batch.collect_images([a, b, a / "x.png", a / "notes.txt"])
    assert imgs == [
        (a / "x.png").resolve(),
        (a / "y.jpg").resolve(),
        (b / "X.tif").resolve(),
        (b / "x.png").resolve(),
        (a / "notes.txt").resolve(),
    ]  # folders by suffix, sorted; a file given by name whatever it is
    names = [it.name for it in batch.name_items(imgs)]
    assert names == ["x", "y", "X", "x-2", "notes"]
    with pytest.raises(batch.BatchUsageError, match="does not exist"):
        batch.collect_images([tmp_path / "nope.png"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(batch.BatchUsageError, match="holds no image"):
        batch.collect_images([tmp_path / "empty"])


def test_headline_and_skip_rule(tmp_path):
    report = {
        "trajectory": {
            "duration_s": 4.5,
            "max_velocity_ratio": 0.99,
            "max_acceleration_ratio": 1.0,
            "max_jerk_ratio": 0.97,
        },
        "tracking": {"tip_rms_mm": 0.12, "max_torque_ratio": 0.4},
    }
    assert batch.headline(report) == {
        "duration_s": 4.5,
        "max_velocity_ratio": 0.99,
        "max_acceleration_ratio": 1.0,
        "max_jerk_ratio": 0.97,
        "max_torque_ratio": 0.4,
        "tip_rms_mm": 0.12,
    }
    assert batch.headline({"trajectory": {"duration_s": 2.0}, "tracking": None})["tip_rms_mm"] is None
    s1, s2 = batch.BatchSettings(simulate=False), batch.BatchSettings(simulate=False, rate_hz=50.0)
    assert batch.settings_hash(s1) == batch.settings_hash(batch.BatchSettings(simulate=False))
    assert batch.settings_hash(s1) != batch.settings_hash(s2)
    item = batch.Item(tmp_path / "d.png", "d")
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "report.json").write_text("{}")
    prev = {
        "status": "done",
        "settings_hash": batch.settings_hash(s1),
        "image_sha256": "abc",
        "out": str(tmp_path / "d"),
    }
    assert batch._skippable(prev, item, tmp_path, batch.settings_hash(s1), "abc")
    assert not batch._skippable(prev, item, tmp_path, batch.settings_hash(s2), "abc")  # other settings
    assert not batch._skippable(prev, item, tmp_path, batch.settings_hash(s1), "abd")  # other bytes
    assert not batch._skippable(dict(prev, status="failed"), item, tmp_path, batch.settings_hash(s1), "abc")
    (tmp_path / "d" / "report.json").unlink()
    assert not batch._skippable(prev, item, tmp_path, batch.settings_hash(s1), "abc")  # its files are gone


# ------------------------------------------------------------------------------------ bad usage


def test_bad_usage_is_one_line_and_writes_nothing(tmp_path, capsys):
    img = _digits(tmp_path / "in", 1)[0]
    out = tmp_path / "out"
    assert main(["batch", "--out", str(out), str(tmp_path / "missing.png")]) == 2
    assert "does not exist" in _one_error(capsys)
    (tmp_path / "empty").mkdir()
    assert main(["batch", "--out", str(out), str(tmp_path / "empty")]) == 2
    assert "holds no image" in _one_error(capsys)
    (tmp_path / "file").write_text("x")
    for bad_out, why in (
        (tmp_path / "file", "is a file, expected a folder"),
        (tmp_path / "file" / "sub", "is not a folder"),
    ):
        assert main(["batch", "--out", str(bad_out), str(img)]) == 2
        assert why in _one_error(capsys)
    assert main(["batch", "--out", str(out), "--rate", "-3", str(img)]) == 2
    assert "argument --rate: expected a positive number, got '-3'" in _one_error(capsys)
    assert main(["batch", "--out", str(out), "--style", "cursive", str(img)]) == 2
    assert "unknown style" in _one_error(capsys)
    assert main(["batch", "--out", str(out)]) == 2  # no INPUT
    assert "the following arguments are required: INPUT" in _one_error(capsys)
    assert not out.exists()


def test_without_ray_says_how_to_install_it(tmp_path, capsys, monkeypatch):
    img = _digits(tmp_path / "in", 1)[0]
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a))
    assert main(["batch", "--out", str(tmp_path / "out"), str(img)]) == 2
    assert "pip install '.[scale]'" in _one_error(capsys)
    assert not (tmp_path / "out").exists()


def test_unreachable_cluster_is_exit_3(tmp_path, capsys):
    img = _digits(tmp_path / "in", 1)[0]
    assert main(["batch", "--no-sim", "--address", "127.0.0.1:9", "--out", str(tmp_path / "out"), str(img)]) == 3
    assert "cannot reach the Ray cluster at '127.0.0.1:9'" in _one_error(capsys)
    assert not (tmp_path / "out").exists()


def test_cli_does_not_import_ray_until_batch_runs():
    import subprocess
    import sys

    code = "import sys, handwriting.cli as c; c.main(['robots']); print('ray' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "False"


# ------------------------------------------------------------------------------------ a real batch


@pytest.mark.slow
def test_batch_on_local_ray_resumes(tmp_path, capsys, monkeypatch):
    imgs = _digits(tmp_path / "in", 5)
    (tmp_path / "in" / "corrupt.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"not a picture" * 8)
    dup = tmp_path / "other" / imgs[0].name  # the same stem from another folder
    dup.parent.mkdir()
    dup.write_bytes(imgs[0].read_bytes())
    out = tmp_path / "out"
    rc = main(["batch", "--no-sim", "--workers", "2", "--out", str(out), str(tmp_path / "in"), str(dup)])
    captured = capsys.readouterr()
    assert rc == 3, captured.err
    assert "batch: 6 done, 1 failed, 0 skipped" in captured.out
    doc = json.loads((out / "batch.json").read_text())
    entries = {Path(e["image"]).name if "other" not in e["image"] else "dup": e for e in doc["items"]}
    assert len(doc["items"]) == 7
    bad = entries["corrupt.png"]
    assert (bad["status"], bad["exit_code"]) == ("failed", 2) and "corrupt.png" in bad["error"]
    assert not (out / "corrupt").exists()
    assert entries["dup"]["out"] == str(out.resolve() / f"{imgs[0].stem}-2")
    for e in doc["items"]:
        if e["status"] == "done":
            f = e["figures"]
            assert (
                0.5 < f["duration_s"] < 30 and 0.9 < max(f["max_velocity_ratio"], f["max_acceleration_ratio"]) <= 1.005
            )
            assert f["tip_rms_mm"] is None and e["stage_seconds"] > 0 and e["error"] is None
            report = json.loads((Path(e["out"]) / "report.json").read_text())
            assert report["trajectory"]["duration_s"] == f["duration_s"]
    # the same files as the single-image command, byte for byte
    single = tmp_path / "single"
    assert main(["--no-sim", "--out", str(single), str(imgs[1])]) == 0
    capsys.readouterr()
    item = out / imgs[1].stem
    assert sorted(p.name for p in item.iterdir()) == sorted(p.name for p in single.iterdir())
    for name in ("joints.csv", "path.csv", "dmp.json"):
        assert (item / name).read_bytes() == (single / name).read_bytes(), name
    # the rerun skips what is done, without starting Ray; the corrupt file fails again
    monkeypatch.setattr(batch, "start_ray", lambda *a: pytest.fail("Ray started for a rerun with nothing to do"))
    rc = main(["batch", "--no-sim", "--workers", "2", "--out", str(out), str(tmp_path / "in"), str(dup)])
    assert rc == 3 and "batch: 0 done, 1 failed, 6 skipped" in capsys.readouterr().out
    doc2 = json.loads((out / "batch.json").read_text())
    assert [e["status"] for e in doc2["items"]] == [
        e["status"] if e["status"] == "failed" else "skipped" for e in doc["items"]
    ]
    assert [e["figures"] for e in doc2["items"]] == [e["figures"] for e in doc["items"]]
