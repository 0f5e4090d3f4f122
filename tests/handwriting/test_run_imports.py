"""The run path imports nothing it does not use: no torch, no matplotlib (fresh interpreters)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _python(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_a_run_imports_neither_torch_nor_matplotlib(tmp_path):
    """A whole run without simulation (model, preprocessing, planning, files, drawing.png)."""
    code = (
        "import sys\n"
        "from pathlib import Path\n"
        "from handwriting.pipeline import RunConfig, run\n"
        "import robots.simulate, robots.replay\n"
        f"r = run(RunConfig(Path('examples/digit3.png'), out=Path({str(tmp_path / 'out')!r}), simulate=False, record=False))\n"
        "heavy = sorted(m for m in sys.modules if m.split('.')[0] in ('torch', 'matplotlib', 'pydrake.all'))\n"
        "print(len(r.files), heavy)\n"
    )
    n, heavy = _python(code).strip().split(" ", 1)
    assert heavy == "[]", heavy
    assert int(n) >= 5


# Loaded by a --no-sim command before the changes of issue 13's whole-command stop, used by none
# of its steps: SciPy's ndimage (one function, handwriting.segment._find_objects now), the
# simulator (robots.replay drew drawing.png through robots.simulate's re-exports), Drake's
# inverse kinematics (the SNOPT fallback, built when a waypoint needs it), toppra (the
# "toppra" retiming solver only), rosbags' ROS 2 type stores (the bag's three types are
# registered into the empty store) and xml.sax.saxutils (path.svg's numbers need no escaping).
UNUSED_BY_A_NO_SIM_RUN = (
    "scipy.ndimage",
    "robots.simulate",
    "robots.control",
    "pydrake.multibody.inverse_kinematics",
    "toppra",
    "rosbags.typesys.stores.ros2_humble",
    "rosbags.typesys.stores.ros2_dashing",
    "xml.sax.saxutils",
)
# ... and what it must load to write its files (so that the test cannot pass on a run that
# stopped early or wrote nothing).
USED_BY_A_NO_SIM_RUN = ("planners.retime", "rosbags.rosbag2", "robots.replay", "cv2", "pydrake.multibody.plant")


def test_a_no_sim_command_imports_only_what_it_uses(tmp_path):
    """The image command with --no-sim, as handwriting.cli runs it: every file written, and none
    of UNUSED_BY_A_NO_SIM_RUN (nor torch, matplotlib, pydrake.all) loaded."""
    out = tmp_path / "o"
    code = (
        "import sys\nfrom handwriting.cli import main\n"
        f"rc = main(['--robot', 'iiwa', 'examples/digit3.png', '--no-sim', '--out', {str(out)!r}])\n"
        "print(rc, ' '.join(sorted(sys.modules)))\n"
    )
    rc, mods = _python(code).strip().splitlines()[-1].split(" ", 1)
    loaded = set(mods.split())
    assert rc == "0"
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["joints.csv", "path.csv", "dmp.json", "report.json", "drawing.png", "joints_bag", "path.svg"]
    )
    assert [m for m in USED_BY_A_NO_SIM_RUN if m not in loaded] == []
    heavy = ("torch", "matplotlib", "pydrake.all", *UNUSED_BY_A_NO_SIM_RUN)
    assert sorted(m for m in loaded if any(m == h or m.startswith(h + ".") for h in heavy)) == []


def test_segments_find_objects_is_scipys():
    """handwriting.segment._find_objects, the stand-in for scipy.ndimage.find_objects, gives the
    same list (the same boxes, None for missing labels) on real ink labels and on random ones
    (gaps in the labels, no ink at all, single pixels, labels touching the borders)."""
    import numpy as np
    from scipy.ndimage import find_objects

    from handwriting.image_files import decode, to_grey
    from handwriting.image_settings import DEFAULT_SETTINGS
    from handwriting.ink import find_ink
    from handwriting.segment import _find_objects

    s = DEFAULT_SETTINGS
    real = 0
    for name in ("digit3.png", "digit2.png", "number2026.png", "digit7.jpg"):
        dec = decode(ROOT / "examples" / name, s, s.work_size)
        labels = find_ink(to_grey(dec, s, s.work_size)[0], s, dec.name).labels
        assert _find_objects(labels) == find_objects(labels), name
        real += len(find_objects(labels))
    assert real >= 7  # number2026.png's four digits among them
    rng = np.random.default_rng(13)
    for k in range(300):
        shape = (int(rng.integers(1, 50)), int(rng.integers(1, 50)))
        labels = rng.integers(0, int(rng.integers(1, 30)), size=shape).astype(np.int32)
        labels[rng.random(shape) < rng.random()] = 0
        assert _find_objects(labels) == find_objects(labels), k


def test_toppra_keeps_working_plots():
    """planners._toppra keeps matplotlib out of the import, and toppra's plt is the real pyplot
    once something asks for it."""
    code = (
        "import sys\n"
        "from planners._toppra import toppra\n"
        "assert not any(m.startswith('matplotlib') for m in sys.modules), 'matplotlib imported'\n"
        "import toppra.algorithm.algorithm as A, toppra.parametrizer as P\n"
        "import matplotlib\n"
        "matplotlib.use('Agg')\n"
        "import matplotlib.pyplot as plt\n"
        "assert A.plt.plot is plt.plot and P.plt.subplot is plt.subplot\n"
        "assert sys.modules['matplotlib'] is matplotlib and hasattr(matplotlib, 'rcParams')\n"
        "print('ok')\n"
    )
    assert _python(code).strip() == "ok"


def test_the_console_script_ends_fast_with_everything_written(tmp_path):
    """console_main skips the interpreter's teardown (os._exit) after the image command: the
    summary must still be printed in full, the files complete, the exit status kept."""
    code = (
        "import sys\nfrom handwriting.cli import console_main\n"
        f"sys.argv = ['handwrite', 'examples/digit3.png', '--no-sim', '--out', {str(tmp_path / 'o')!r}]\n"
        "console_main()\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert lines[0].startswith("iiwa: wrote 1 digit") and lines[-1].startswith("files: ")
    assert (tmp_path / "o" / "report.json").stat().st_size > 100
    bad = subprocess.run(
        [sys.executable, "-c", code.replace("examples/digit3.png", "missing.png")],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert bad.returncode == 2 and bad.stderr.strip().splitlines()[-1].startswith("handwrite: error: ")
