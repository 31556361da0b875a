"""``workbench matrix`` (same realisations for every combination) and ``workbench compare``."""

import json
import re
from pathlib import Path
from typing import Literal

import numba as nb
import numpy as np
import pytest

from workbench.commands import compare
from workbench.components import CONTROLLERS, STEP_SIGNATURE, Fields, Model, Output, Spec
from workbench.components.schema import Section
from workbench.errors import WorkbenchError
from workbench.scenario import read_toml
from workbench.sim import simulate
from workbench.studies import matrix

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "scenarios" / "estimator_bench.toml"
SHORT = ["duration_s=1.5"]


# A test controller that draws from its own random stream (as a real one with dither or
# process noise would): if streams were shared, it would shift the vehicle's and sensors' noise.
class DitherConfig(Section):
    type: Literal["test-dither"] = "test-dither"
    amplitude_nm: float = 0.3


DITHER = Spec(params=Fields(amplitude=1), state=Fields(k0=1), noise_width=3,
              outputs=(Output("torque", signal="tau_cmd"),))
DP, DS, DI = DITHER.P, DITHER.S, DITHER.I


@nb.njit(STEP_SIGNATURE, cache=True)
def _dither_step(f, i, s, bus, k):
    j = 1 + 3 * (k - int(s[DS.k0]))
    for a in range(3):
        bus[i[DI.torque] + a] = f[DP.amplitude] * s[j + a]


def _build_dither(cfg, ctx):
    rng = ctx.rng()

    def prepare(s, k0, n, like=None):  # this chunk's draws into the rows the runner reserved
        s[DS.k0] = k0
        s[1:1 + 3 * n] = rng.standard_normal(3 * n)

    return Model(params={"amplitude": cfg.amplitude_nm}, prepare=prepare)


@pytest.fixture(scope="module", autouse=True)
def _components(register_module):
    register_module(CONTROLLERS, "test-dither", DitherConfig, DITHER, _dither_step, _build_dither)


def runs(estimators, controllers, sets=SHORT, **extra):
    out = {}
    for _v, e, c, scenario in matrix.scenarios(BENCH, estimators, controllers, sets):
        out[(e, c)] = simulate(scenario.with_overrides([f"{k}={v}" for k, v in extra.items()]))
    return out


def test_every_combination_sees_the_same_vehicle_motion_and_sensor_noise():
    r = runs(["kalman", "complementary"], ["none", "test-dither"])
    ref = r[("kalman", "none")]
    sensors = [n for n in ref.signals if n.startswith("sensors.")]
    assert {"sensors.gyro", "sensors.base", "sensors.encoder"} <= set(sensors)
    for key, run in r.items():
        assert np.array_equal(run.vehicle_rpy, ref.vehicle_rpy), key
        # The base gyro measures the vehicle only: its samples (noise included) are the same bits
        # whatever the controller does with the antenna.
        assert np.array_equal(run.signals["sensors.base"], ref.signals["sensors.base"]), key
    # The controller does change the antenna's motion (so the comparison above is not vacuous) …
    assert not np.array_equal(r[("kalman", "test-dither")].q, ref.q)
    # … and with one controller, every sensor sample is identical across estimators.
    for c in ("none", "test-dither"):
        for name in sensors:
            assert np.array_equal(r[("kalman", c)].signals[name],
                                  r[("complementary", c)].signals[name]), (c, name)
    # A controller drawing random numbers but applying none: all sensors as without controller.
    quiet = runs(["kalman"], ["test-dither"], **{"controller.amplitude_nm": 0.0})
    for name in sensors:
        assert np.array_equal(quiet[("kalman", "test-dither")].signals[name],
                              ref.signals[name]), name
    # Another seed is another realisation.
    other = runs(["kalman"], ["none"], seed=12)[("kalman", "none")]
    assert not np.array_equal(other.vehicle_rpy, ref.vehicle_rpy)


def test_swapping_a_section_keeps_only_the_shared_input_keys():
    data = read_toml(BENCH)
    data["estimator"]["angle_noise_deg"] = 0.004  # Kalman-only tuning
    comp = matrix.with_component(data, "estimator", "complementary")
    assert comp["estimator"] == {"type": "complementary", "base_gyro": "base"}
    assert matrix.with_component(data, "estimator", "kalman")["estimator"] == data["estimator"]
    assert "controller" not in matrix.with_component(data, "controller", "none")
    assert matrix.with_component(data, "controller", "test-dither")["controller"] == \
        {"type": "test-dither"}
    assert data["estimator"]["type"] == "kalman"  # the input is not modified
    assert [(e, c) for e, c, _ in matrix.combinations(data, [], ["none"])] == [("kalman", "none")]
    assert [(e, c) for e, c, _ in matrix.combinations(data, ["kalman,complementary"], [])] == \
        [("kalman", "none"), ("complementary", "none")]


def test_unknown_names_and_bad_seeds_are_one_line_errors():
    with pytest.raises(WorkbenchError, match=r"--estimator: unknown estimator 'nope' \(known:"):
        matrix.scenarios(BENCH, ["nope"], ["none"])
    with pytest.raises(WorkbenchError, match="--seeds"):
        matrix.main(BENCH, ["kalman"], ["none"], seeds=0)
    with pytest.raises(WorkbenchError, match="estimator_bench.toml"):
        matrix.scenarios(BENCH, ["kalman"], ["none"], ["estimator.typo=1"])


def test_matrix_json_and_table(tmp_path, capsys):
    png = tmp_path / "matrix.png"
    assert matrix.main(BENCH, ["kalman,complementary"], ["none", "test-dither"], seeds=2,
                       sets=SHORT, plot=png, as_json=True) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scenario"] == "estimator_bench" and out["seeds"] == [11, 12]
    assert out["variants"] == [] and {c["variant"] for c in out["combinations"]} == {None}
    assert out["plot"] == str(png) and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    combos = out["combinations"]
    assert [(c["estimator"], c["controller"]) for c in combos] == [
        ("kalman", "none"), ("kalman", "test-dither"),
        ("complementary", "none"), ("complementary", "test-dither")]
    for c in combos:
        rms = c["kpis"]["pointing_error_rms_deg"]
        assert set(rms) == {"mean", "std", "n"} and rms["n"] == 2 and len(c["runs"]) == 2
        values = [r["pointing_error_rms_deg"] for r in c["runs"]]
        assert rms["mean"] == pytest.approx(np.mean(values))
        assert rms["std"] == pytest.approx(np.std(values))
    # No controller: the pointing is the same whatever the estimator (it drives nothing).
    def pointing(run):
        return {k: v for k, v in run.items() if not k.startswith("estimator_")}

    assert [pointing(r) for r in combos[0]["runs"]] == [pointing(r) for r in combos[2]["runs"]]
    assert combos[0]["runs"] != combos[2]["runs"]  # … but the estimates differ

    matrix.main(BENCH, ["kalman,complementary"], ["none"], seeds=2, sets=SHORT, plot=png, force=True)
    text = capsys.readouterr().out
    header, controllers = text.splitlines()[:2]
    assert header.split()[1:] == ["kalman", "complementary"]
    assert controllers.split()[1:] == ["none", "none"]
    assert "pointing_error_rms_deg" in text and " ± " in text and f"wrote {png}" in text


def test_summarise_skips_missing_values_and_counts_them():
    s = matrix.summarise({("a", "b"): [{"x": 1.0, "t": None, "ok": True},
                                       {"x": 3.0, "t": 2.0, "ok": False}]})
    k = s[0]["kpis"]
    assert k["x"] == {"mean": 2.0, "std": 1.0, "n": 2}
    assert k["t"] == {"mean": 2.0, "std": 0.0, "n": 1} and k["ok"]["mean"] == 0.5
    assert "(1/2)" in matrix.format_table(s, 2)


# ------------------------------------------------------------------------------ variants
RF = ROOT / "scenarios" / "ship_rf_tracking.toml"
INS_ONLY = "ins-only:-tracking.rf;-compliance.rf;-estimators.rf"


def test_variant_syntax():
    v = matrix.parse_variant('bias:sensors.ahrs.bias_deg=[0.0,0.0,1.0];estimators.rf.method='
                             '"step-track"')
    assert v.name == "bias"
    assert v.overrides == ("sensors.ahrs.bias_deg=[0.0,0.0,1.0]",
                           'estimators.rf.method="step-track"')
    # ';' inside a TOML string (either quote, an escaped quote) does not split; blanks go
    v = matrix.parse_variant(r"""d: description="a;b \";c" ; name='x;y';""")
    assert v.overrides == (r'description="a;b \";c"', "name='x;y'")
    assert matrix.parse_variant(INS_ONLY).overrides == ("-tracking.rf", "-compliance.rf",
                                                        "-estimators.rf")
    assert matrix.parse_variant("as-is:") == matrix.Variant("as-is", ())
    # the items as --set reads them (the value after '=' is TOML), removals in order
    data = matrix.apply_variant({"a": {"b": 1}, "c": 2},
                                matrix.parse_variant('v:a.b=[1.5,2];-c;d.e="s;t"'))
    assert data == {"a": {"b": [1.5, 2]}, "d": {"e": "s;t"}}
    bad = {"no-colon": "expected NAME:KEY=VALUE", ":x=1": "expected NAME",
           "a b:x=1": "expected NAME", "v:method": "'method': expected key.path=value or -key",
           "v:-": "empty key name", "v:a..b=1": "empty key name",
           "v:seed=3": "seed: not a variant key"}
    for text, message in bad.items():
        with pytest.raises(WorkbenchError, match=re.escape(message)):
            matrix.parse_variant(text)
    with pytest.raises(WorkbenchError, match="--variant 'v': the name is given twice"):
        matrix.parse_variants(["v:x=1", "w:", "v:y=2"])


def test_variants_are_the_outer_axis_and_apply_after_set():
    combos = matrix.scenarios(BENCH, ["kalman,complementary"], ["none"],
                              SHORT + ["vehicle.roll_amp_deg=3.0"],
                              ["as-set:", "calm:vehicle.roll_amp_deg=1.0;vehicle.pitch_amp_deg=0.5"])
    assert [c[:3] for c in combos] == [("as-set", "kalman", "none"),
                                       ("as-set", "complementary", "none"),
                                       ("calm", "kalman", "none"), ("calm", "complementary", "none")]
    roll = [c[3].resolved()["vehicle"]["roll_amp_deg"] for c in combos]
    pitch = [c[3].resolved()["vehicle"]["pitch_amp_deg"] for c in combos]
    assert roll == [3.0, 3.0, 1.0, 1.0] and pitch == [5.0, 5.0, 0.5, 0.5]
    assert [c[3].resolved()["estimator"]["type"] for c in combos] == ["kalman", "complementary"] * 2
    assert {c[3].config.duration_s for c in combos} == {1.5}
    # without variants: one (None) variant, the combinations as before
    assert [c[:3] for c in matrix.scenarios(BENCH, ["kalman"], ["none"], SHORT)] == \
        [(None, "kalman", "none")]


def test_rf_variants_resolve_to_their_method_and_ins_only_to_no_rf():
    combos = matrix.scenarios(RF, [], [], ["duration_s=1.0"], [
        INS_ONLY, 'scan:estimators.rf.method="conical-scan";estimators.rf.scan_radius_deg=0.1',
        'step:estimators.rf.method="step-track"'])
    cfg = {v: scenario.resolved() for v, _e, _c, scenario in combos}
    assert list(cfg) == ["ins-only", "scan", "step"]
    assert "rf" not in (cfg["ins-only"].get("estimators") or {})
    assert cfg["ins-only"]["tracking"].get("rf") is None
    assert cfg["ins-only"]["compliance"].get("rf") is None
    assert cfg["ins-only"]["sensors"]["beacon"]["type"] == "beacon"  # still received
    assert cfg["scan"]["estimators"]["rf"]["method"] == "conical-scan"
    assert cfg["scan"]["estimators"]["rf"]["scan_radius_deg"] == 0.1
    assert cfg["step"]["estimators"]["rf"]["method"] == "step-track"
    assert cfg["step"]["tracking"]["rf"] == "estimators.rf"
    assert read_toml(RF)["estimators"]["rf"]["method"] == "monopulse"  # the file's own


def test_variants_see_the_same_vehicle_motion_and_sensor_noise():
    """The method and the RF tracking on or off change the antenna's motion, never the random
    streams: the base gyro and the AHRS (they measure the vehicle only) read the same bits."""
    combos = matrix.scenarios(RF, [], [], ["duration_s=5.0"], [  # the lock is at ~4 s
        "mono:", 'step:estimators.rf.method="step-track"', INS_ONLY])
    r = {v: simulate(scenario) for v, _e, _c, scenario in combos}
    ref = r["mono"]
    for v, run in r.items():
        assert np.array_equal(run.vehicle_rpy, ref.vehicle_rpy), v
        for name in ("sensors.base", "sensors.ahrs"):
            assert np.array_equal(run.signals[name], ref.signals[name]), (v, name)
    # the variants do move the antenna differently (the comparison above is not vacuous) …
    assert not np.array_equal(r["step"].q, ref.q) and not np.array_equal(r["ins-only"].q, ref.q)
    # … and another seed is another realisation of the same sensor
    other = simulate(combos[0][3].with_overrides(["seed=3"]))
    assert not np.array_equal(other.signals["sensors.base"], ref.signals["sensors.base"])


def test_bad_variants_are_one_line_errors_before_anything_runs(capsys, monkeypatch,
                                                                 tmp_path):
    import workbench.sim
    from workbench.commands.main import main as cli

    def no_run(*a, **k):
        raise AssertionError("a combination ran before every variant was checked")

    monkeypatch.setattr(workbench.sim, "simulate", no_run)  # what run_matrix calls
    with pytest.raises(AssertionError, match="ran before"):  # (the patch is the one it calls)
        matrix.main(RF, [], [], sets=["duration_s=0.5"], variants=["ok:"], plot=tmp_path / "x.png")
    cases = [('typo:estimators.rf.methd="step-track"',
              "--variant 'typo' (", "estimators.rf.methd: unknown key (did you mean 'method'?)"),
             ('bad:estimators.rf.method="phased"', "--variant 'bad' (", "estimators.rf.method"),
             ("wired:-estimators.rf", "--variant 'wired' (", "tracking.rf: 'estimators.rf'"),
             ("gone:-tracking.nope", "--variant 'gone'", "no tracking.nope to remove"),
             ("noname", "--variant 'noname'", "expected NAME:KEY=VALUE")]
    for text, where, what in cases:
        # a good variant first: nothing may run before the bad one is found
        status = cli(["matrix", str(RF), "--set", "duration_s=0.5", "--variant", "ok:",
                      "--variant", text, "--plot", str(tmp_path / "never.png")])
        err = capsys.readouterr().err
        assert status == 2, text
        assert err.count("\n") == 1 and err.startswith("error: "), err
        assert where in err and what in err, err
    assert not (tmp_path / "never.png").exists()


def bars(ax):
    """The bar groups of an axis (one per KPI), without the error bars' containers."""
    from matplotlib.container import BarContainer

    return [c for c in ax.containers if isinstance(c, BarContainer)]


def test_rf_methods_side_by_side_json_and_plot(tmp_path, capsys):
    png = tmp_path / "rf.png"
    assert matrix.main(RF, [], [], sets=["duration_s=6.0"], plot=png, as_json=True,
                       variants=[INS_ONLY, "monopulse:"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["variants"] == [{"name": "ins-only", "overrides": ["-tracking.rf",
                                                                  "-compliance.rf",
                                                                  "-estimators.rf"]},
                               {"name": "monopulse", "overrides": []}]
    ins, mono = out["combinations"]
    assert (ins["variant"], ins["estimator"], ins["controller"]) == ("ins-only", "kalman",
                                                                     "cascade")
    # the beacon is still received without RF tracking: the link KPIs, but no lock
    assert ins["kpis"]["rf_cn0_mean_dbhz"]["n"] == 1
    assert "rf_time_to_lock_s" not in ins["kpis"]
    lock = mono["kpis"]["rf_time_to_lock_s"]["mean"]
    assert 1.0 < lock < 6.0  # the slew from stow and the search (docs: 3.5-4.5 s)
    import matplotlib.image
    import matplotlib.pyplot as plt

    image = matplotlib.image.imread(png)
    assert image.ndim == 3 and image.shape[0] > 4 * 2.6 * 110  # five panels of 2.6 in at 110 dpi

    fig = matrix.figure(matrix.summarise({("ins-only", "kalman", "cascade"): ins["runs"],
                                          ("monopulse", "kalman", "cascade"): mono["runs"]}))
    try:
        axes = {ax.get_ylabel(): ax for ax in fig.axes}
        db = next(ax for label, ax in axes.items() if label.endswith("[dB]"))
        lock_ax = axes["RF: time to lock [s]"]
        # group labels: the variant only (estimator and controller do not vary)
        assert [t.get_text() for t in db.get_xticklabels()] == ["ins-only", "monopulse"]
        heights = [b.get_height() for b in bars(db)[0]]
        assert heights == pytest.approx([ins["runs"][0]["rf_pointing_loss_mean_db"],
                                         mono["runs"][0]["rf_pointing_loss_mean_db"]])
        assert lock_ax.texts[0].get_text() == "n/a"
        assert bars(lock_ax)[0][1].get_height() == pytest.approx(lock)
        pointing = next(ax for label, ax in axes.items() if label.startswith("pointing error"))
        assert any(list(line.get_ydata()) == [0.2, 0.2] for line in pointing.get_lines())
    finally:
        plt.close(fig)


# ------------------------------------------------------------------------------ compare logs
@pytest.fixture(scope="module")
def two_logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("logs")
    out = []
    for _v, _e, c, scenario in matrix.scenarios(BENCH, ["kalman"], ["none", "test-dither"],
                                                SHORT):
        path = d / f"bench-{c}.mcap"
        out.append((path, simulate(scenario, path, keep=True)))
    return out


def test_compare_two_logs(two_logs, tmp_path, capsys):
    (a, ra), (b, rb) = two_logs
    png = tmp_path / "cmp.png"
    assert compare.main([str(a), str(b)], plot=png, as_json=True) == 0
    out = json.loads(capsys.readouterr().out)
    assert [x["path"] for x in out["logs"]] == [str(a), str(b)]
    assert out["logs"][0]["kpis"] == pytest.approx(ra.kpis)
    assert out["logs"][1]["kpis"] == pytest.approx(rb.kpis)
    assert out["logs"][0]["scenario"] == "estimator_bench" and out["logs"][0]["seed"] == "11"
    assert png.read_bytes()[:4] == b"\x89PNG"
    run = compare.load(a)
    np.testing.assert_allclose(run["error_deg"], np.degrees(ra.pointing_error), rtol=1e-12)
    np.testing.assert_allclose(run["t"], ra.t, atol=1e-9)

    compare.main([str(a), str(b)], plot=png, force=True)
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["log", "bench-none", "bench-test-dither"]
    row = next(line for line in lines if line.startswith("pointing_error_rms_deg "))
    assert row.split()[1:] == [f"{ra.kpis['pointing_error_rms_deg']:.6g}",
                               f"{rb.kpis['pointing_error_rms_deg']:.6g}"]


def test_compare_errors_name_the_file(tmp_path, two_logs):
    missing = tmp_path / "gone.mcap"
    with pytest.raises(WorkbenchError, match="gone.mcap: no such log file"):
        compare.main([str(two_logs[0][0]), str(missing)])
    junk = tmp_path / "junk.mcap"
    junk.write_text("not a log\n")
    with pytest.raises(WorkbenchError, match="junk.mcap: not an MCAP file"):
        compare.main([str(junk)])
    from workbench.io.log import Recorder

    empty = tmp_path / "empty.mcap"
    Recorder(empty).close()
    with pytest.raises(WorkbenchError, match="empty.mcap: not a workbench run log"):
        compare.main([str(empty)])
    with pytest.raises(WorkbenchError, match="at least one"):
        compare.main([])


def test_log_labels_stay_distinct():
    assert compare.labels(["a/run.mcap", "b/run.mcap"]) == ["a/run", "b/run"]
    assert compare.labels(["x.mcap", "y.mcap"]) == ["x", "y"]
    assert compare.labels(["x.mcap", "x.mcap"]) == ["1:x", "2:x"]
