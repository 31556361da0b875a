"""The notebook example (docs/examples/, percent format) runs as a script and as a notebook, and
shows what it says: a 30-line user estimator that corrects the encoder's half count beats
``kalman``, whose bias is that half count (−180°/65536 for a 16-bit encoder read with floor)."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "docs" / "examples" / "user_estimator.py"
HALF_COUNT_DEG = 180.0 / 65536


def _figures(text: str) -> dict:
    found = re.findall(r"^(\S+)\s+azimuth RMSE (\S+)°, bias (\S+)°$", text, re.M)
    return {name: (float(rmse), float(bias)) for name, rmse, bias in found}


def _check(text: str) -> None:
    fig = _figures(text)
    assert set(fig) == {"kalman", "alpha-beta"}, text
    assert fig["kalman"][1] == pytest.approx(-HALF_COUNT_DEG, rel=0.01)  # the half count
    assert abs(fig["alpha-beta"][1]) < 0.05 * HALF_COUNT_DEG  # corrected
    assert fig["alpha-beta"][0] < 0.5 * fig["kalman"][0]


@pytest.mark.slow
def test_the_example_runs_as_a_script():
    out = subprocess.run([sys.executable, str(EXAMPLE)], cwd=ROOT, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    _check(out.stdout)
    assert (ROOT / "logs" / "example-ship.png").stat().st_size > 20_000


@pytest.mark.slow
def test_the_example_runs_as_a_notebook(tmp_path):
    jupytext = pytest.importorskip("jupytext")
    from nbclient import NotebookClient

    nb = jupytext.read(EXAMPLE)
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(ROOT)}}).execute()
    text = "".join(o.get("text", "") for cell in nb.cells if cell.cell_type == "code"
                   for o in cell.get("outputs", []))
    _check(text)
