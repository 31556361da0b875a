"""`--force` is the one way to overwrite (#15): every command that writes a file refuses an existing
one without it, with one line naming the file and the flag, before any work, and leaves it as it
was."""

import pytest

from workbench.commands.main import main
from workbench.scenario import shipped

SHIP = str(shipped("ship_tracking"))
BENCH = str(shipped("estimator_bench"))


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    path = tmp_path_factory.mktemp("force") / "run.mcap"
    assert main(["run", SHIP, "--duration", "1", "--out", str(path)]) == 0
    return path


@pytest.mark.parametrize("argv", [
    ["design", SHIP, "--plot", "{out}"],
    ["matrix", BENCH, "--estimator", "kalman", "--controller", "none", "--set", "duration_s=1",
     "--plot", "{out}"],
    ["compare-estimators", BENCH, "--estimator", "kalman", "--set", "duration_s=1",
     "--plot", "{out}"],
    ["compare", "{log}", "--plot", "{out}"],
    ["view", "{log}", "--save", "{out}"],
    ["run", SHIP, "--duration", "1", "--no-log", "--plot", "{out}"],
    ["run", SHIP, "--duration", "1", "--out", "{out}"],
    ["reproduce", "{log}", "--out", "{out}"],
], ids=lambda a: a[0] + ("-" + a[-2] if a[-2].startswith("--") else ""))
def test_an_existing_output_is_kept_without_force(argv, log, tmp_path, capsys):
    out = tmp_path / "existing.bin"
    out.write_bytes(b"keep me")
    args = [a.format(out=out, log=log) for a in argv]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(out) in err[0] and "--force" in err[0], err
    assert out.read_bytes() == b"keep me"


@pytest.mark.parametrize("name", ["validate-fig7-velocity-sign.png", "validate-sign.mcap"])
def test_validate_keeps_its_earlier_plots_and_log_without_force(name, tmp_path, capsys):
    """``validate`` writes fixed names (``validate-fig7-velocity-<law>.png`` …) into ``--out``: an
    earlier one is refused before the run, and replaced with ``--force``."""
    out = tmp_path / name
    out.write_bytes(b"keep me")
    assert main(["validate", "--duration", "1", "--repeats", "1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(out) in err[0] and "--force" in err[0], err
    assert out.read_bytes() == b"keep me"
    assert main(["validate", "--duration", "1", "--repeats", "1", "--out", str(tmp_path),
                 "--force", "--json"]) == 0
    assert out.read_bytes() != b"keep me"
