"""No traceback reaches a user (#15): an exception nobody foresaw — a bug, or a failure inside a
component's own code — ends the command with one `error:` line naming it and where it was raised
(exit 1), and a run's log is kept, marked incomplete with the reason."""

import pytest

from workbench.commands.main import main
from workbench.io.log import read_log
from workbench.scenario import shipped
from workbench.sim import run as sim_run

SHIP = str(shipped("ship_tracking"))


@pytest.fixture
def failing_second_chunk(monkeypatch):
    advance = sim_run._Run.advance
    calls = []

    def broken(self, k0, n, *args, **kw):
        calls.append(k0)
        if len(calls) == 2:
            raise ZeroDivisionError("float division by zero")
        return advance(self, k0, n, *args, **kw)

    monkeypatch.setattr(sim_run._Run, "advance", broken)


def test_an_unforeseen_exception_is_one_line_and_the_log_is_kept(failing_second_chunk, tmp_path,
                                                                    capsys):
    log = tmp_path / "run.mcap"
    assert main(["run", SHIP, "--duration", "20", "--out", str(log)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("error: ZeroDivisionError: float division by zero (at "), err
    assert "WORKBENCH_DEBUG=1" in err[0]
    meta = read_log(log).metadata
    assert meta["status"]["status"] == "incomplete"
    assert "ZeroDivisionError" in meta["status"]["reason"]


def test_workbench_debug_shows_the_traceback(failing_second_chunk, monkeypatch):
    monkeypatch.setenv("WORKBENCH_DEBUG", "1")
    with pytest.raises(ZeroDivisionError):
        main(["run", SHIP, "--duration", "20", "--no-log"])
