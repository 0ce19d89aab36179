"""The paper's studies against a fake simulator with warpnet.Simulator's ``run`` signature (no warp):
files written in order, resume after an interruption, the CLI, the perception-noise wiring, plots."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import uq
from uq import cli
from uq.results import load_npz, load_outputs
from warpnet.params import CONTROL_NAMES, SPACE, TARGET_NAMES

Z_TOL = 5.0  # standard errors allowed (bootstrap SE on the same evaluations)


class FakePolicy:
    """Aims the net at the observed position: psi_1 = 10 x_obs, psi_2 = 10 y_obs,
    F = 8.5 + (z_obs + 50) / 10."""

    name = "fake-policy"

    def __call__(self, obs):
        obs = np.asarray(obs, float)
        c = np.tile(SPACE.mean[9:], (len(obs), 1))
        c[:, 0] = 10 * obs[:, 0]
        c[:, 1] = 10 * obs[:, 1]
        c[:, 8] = 8.5 + (obs[:, 2] + 50) / 10
        return c


class FakeSim:
    """Analytic stand-in for warpnet.Simulator: cqi = 0.1 + ((x - psi_1/10)^2 + (y - psi_2/10)^2) / 20,
    fuel = 0.02 F_T (1 + ((z + 50) / 10)^2); worlds with |x| > 8.8 "diverge" (ok False, NaN outputs)."""

    def __init__(self, fail_after: int | None = None, check_dir: Path | None = None):
        self.rows = self.calls = 0
        self.fail_after = fail_after
        self.check_dir = check_dir
        self.seen: list[tuple[np.ndarray, np.ndarray | None]] = []

    def run(self, scenarios, controller=None, observations=None):
        if self.check_dir is not None and self.calls == 0:  # the design is on disk before any evaluation
            assert (self.check_dir / "design.npz").exists() or (self.check_dir / "mc_design.npz").exists()
            assert not (self.check_dir / "outputs.npz").exists()
        if self.fail_after is not None and self.calls >= self.fail_after:
            raise RuntimeError("simulated interruption")
        S = np.asarray(scenarios, float)
        if controller is None:
            assert S.shape[1] == 18
            targets, controls = S[:, :9], S[:, 9:]
        else:
            assert S.shape[1] == len(TARGET_NAMES)
            targets = S
            obs = targets if observations is None else np.asarray(observations, float)
            controls = controller(obs)
            assert controls.shape == (len(S), len(CONTROL_NAMES))
        self.seen.append((targets.copy(), None if observations is None else np.asarray(observations).copy()))
        x, y, z = targets[:, 0], targets[:, 1], targets[:, 2]
        cqi = 0.1 + ((x - controls[:, 0] / 10) ** 2 + (y - controls[:, 1] / 10) ** 2) / 20
        fuel = 0.02 * controls[:, 8] * (1 + ((z + 50) / 10) ** 2)
        ok = np.abs(x) <= 8.8
        cqi, fuel = np.where(ok, cqi, np.nan), np.where(ok, fuel, np.nan)
        self.rows += len(S)
        self.calls += 1
        return SimpleNamespace(cqi=cqi, fuel=fuel, ok=ok, success=(cqi < 2.5), status=np.zeros(len(S), int))


def _nonempty(p: Path) -> bool:
    return p.exists() and p.stat().st_size > 0


def test_fixed_control_study_writes_everything(tmp_path):
    out = tmp_path / "fixed"
    sim = FakeSim(check_dir=out)
    with pytest.warns(UserWarning, match="excluded"):  # |X_D| > 8.8 worlds diverge: reported
        uq.fixed_control_sobol(sim, M=64, out=out, chunk_size=100, n_boot=50)
    assert sim.rows == 64 * 5 and sim.calls == 4  # 320 rows in chunks of 100
    for f in ("design.npz", "outputs.npz", "sobol.json", "sobol.png", "scatter_cqi.png", "scatter_fuel.png",
              "scatter_log1p_cqi.png"):
        assert _nonempty(out / f), f
    assert len(list((out / "chunks").glob("chunk_*.npz"))) == 4
    # every row a full scenario with the controls at their means (Fixed Control)
    targets = np.concatenate([t for t, _ in sim.seen])
    assert targets.shape == (320, 9)
    res = uq.load_study(out)
    assert set(res.outputs) == {"cqi", "fuel", "log1p_cqi"}
    o = res.outputs["cqi"]
    assert o.n_excluded > 0 and o.M == 64 - o.n_excluded and o.notes
    assert res.design["M"] == 64 and res.design["seed"] == 0 and res.analysis["n_boot"] == 50
    assert res.config["timings"]["rows_evaluated_this_run"] == 320
    outs, extra = load_outputs(out / "outputs.npz")
    np.testing.assert_array_equal(extra["X"], load_npz(out / "design.npz")["X"])
    # the study's indices are exactly those of analyze_sobol on the same design and outputs
    d = uq.SaltelliDesign.from_config(res.design)
    with pytest.warns(UserWarning):
        direct = uq.analyze_sobol(d, {"cqi": outs["cqi"], "fuel": outs["fuel"]}, n_boot=50,
                                  transforms=uq.LOG1P_CQI)
    np.testing.assert_array_equal(direct.S("fuel"), res.S("fuel"))
    np.testing.assert_array_equal(direct.outputs["cqi"].first_ci["saltelli2010"], o.first_ci["saltelli2010"])
    with pytest.raises(FileExistsError, match="resume"):
        uq.fixed_control_sobol(FakeSim(), M=64, out=out)


def test_resume_after_interruption(tmp_path):
    M, cs = 32, 40  # 160 rows, 4 chunks
    ref = uq.fixed_control_sobol(FakeSim(), M=M, out=tmp_path / "ref", chunk_size=cs, n_boot=30, seed=4,
                                 plots=False)
    out = tmp_path / "run"
    first = FakeSim(fail_after=2)
    with pytest.raises(RuntimeError, match="interruption"):
        uq.fixed_control_sobol(first, M=M, out=out, chunk_size=cs, n_boot=30, seed=4)
    assert first.rows == 80
    assert len(list((out / "chunks").glob("chunk_*.npz"))) == 2
    assert not (out / "outputs.npz").exists() and not (out / "sobol.json").exists()
    with pytest.raises(FileExistsError):
        uq.fixed_control_sobol(FakeSim(), M=M, out=out, chunk_size=cs, n_boot=30, seed=4)
    with pytest.raises(ValueError, match="different settings"):
        uq.fixed_control_sobol(FakeSim(), M=M, out=out, chunk_size=cs, n_boot=30, seed=5, resume=True)
    second = FakeSim()
    st = uq.fixed_control_sobol(second, M=M, out=out, chunk_size=cs, n_boot=30, seed=4, resume=True,
                                plots=False)
    assert second.rows == 80 and second.calls == 2  # only the two missing chunks
    assert first.rows + second.rows == M * 5
    a, b = uq.load(out / "sobol.json"), uq.load(tmp_path / "ref" / "sobol.json")
    for k in a.outputs:
        np.testing.assert_array_equal(a.S(k), b.S(k))
        np.testing.assert_array_equal(a.ST(k), b.ST(k))
        np.testing.assert_array_equal(a.outputs[k].total_ci["jansen"], b.outputs[k].total_ci["jansen"])
    np.testing.assert_array_equal(st.outputs["fuel"], ref.outputs["fuel"])
    done = FakeSim()  # resuming a finished study evaluates nothing
    uq.fixed_control_sobol(done, M=M, out=out, chunk_size=cs, n_boot=30, seed=4, resume=True, plots=False)
    assert done.rows == 0


def test_active_noise_study_wiring_and_indices():
    """True target at the mean; the policy sees mean + noise. With FakeSim, cqi = 0.1 + (nx^2 + ny^2)/20
    (S = ST = 0.5, 0.5, 0) and fuel = 0.02 (8.5 + nz / 10) (S = ST = 0, 0, 1) exactly."""
    sim = FakeSim()
    st = uq.active_noise_sobol(sim, FakePolicy(), M=2048, n_boot=200)
    res = st.result
    assert res.inputs == ("noise_X_D", "noise_Y_D", "noise_Z_D")
    targets, obs = sim.seen[0]
    np.testing.assert_array_equal(targets, np.broadcast_to(SPACE.mean[:9], targets.shape))
    d = uq.SaltelliDesign.from_config(res.design)
    np.testing.assert_allclose(obs[:, :3] - targets[:, :3], d.X, atol=1e-12)
    np.testing.assert_array_equal(obs[:, 3:], targets[:, 3:])
    for name, exact in (("cqi", [0.5, 0.5, 0.0]), ("fuel", [0.0, 0.0, 1.0])):
        o = res.outputs[name]
        for est, val in (("saltelli2010", o.first), ("jansen", o.total)):
            se = (o.first_se if val is o.first else o.total_se)[est]
            assert np.all(np.abs(val[est] - exact) <= Z_TOL * se + 1e-9), (name, est, val[est], se)
    with pytest.raises(ValueError, match="controller"):
        uq.active_noise_sobol(FakeSim(), None, M=8)


def test_active_control_and_all_inputs(tmp_path):
    sim = FakeSim()
    with pytest.warns(UserWarning, match="constant"):
        st = uq.active_control_sobol(sim, FakePolicy(), M=16, n_boot=0)
    assert np.all(np.isnan(st.result.S("cqi"))) and "variance 0" in st.result.outputs["cqi"].notes[0]
    assert sim.rows == 16 * 5
    assert sim.seen[0][1] is None  # no noise: observations default to the targets
    # the policy aims at the true target: cqi is constant 0.1 where ok
    assert np.allclose(st.outputs["cqi"][np.isfinite(st.outputs["cqi"])], 0.1)
    with pytest.raises(ValueError, match="controller"):
        uq.active_control_sobol(FakeSim(), None, M=8)
    sim = FakeSim()
    with pytest.warns(UserWarning):
        st = uq.all_inputs_sobol(sim, M=8, n_boot=0, outputs=("fuel",))
    assert sim.rows == 8 * 20 and st.result.inputs == SPACE.names
    # a plain evaluator (a surrogate) works in place of a simulator
    st = uq.all_inputs_sobol(lambda X: {"fuel": X[:, 17] * 0.01}, M=8, n_boot=0, outputs=("fuel",))
    assert np.argmax(st.result.ST("fuel")) == 17


def test_perturbation_vs_mc_study(tmp_path):
    out = tmp_path / "pert"
    sim = FakeSim(check_dir=None)
    st = uq.perturbation_vs_mc(sim, n_mc=300, out=out, chunk_size=100)
    pert, mc = st.result["perturbation"], st.result["montecarlo"]
    assert pert.n_runs == 4 and sim.calls == 1 + 3 and sim.rows == 4 + 300
    for f in ("perturbation.json", "mc_design.npz", "mc_outputs.npz", "montecarlo.json",
              "perturbation_vs_mc.json", "perturbation_vs_mc.png"):
        assert _nonempty(out / f), f
    summary = uq.load_study(out)
    assert set(summary["comparison"]) == {"cqi", "fuel", "log1p_cqi"}
    x = mc.X[:, :3]
    assert np.all(np.abs(x[:, :2]) <= 9)  # truncated to the bounds
    # Fixed control, fuel = 0.02 * 8.5 * (1 + ((z + 50)/10)^2): at the mean its z-gradient is 0 but the
    # forward difference with delta = 1 sees the curvature: g = 0.17 * 1 / 100
    np.testing.assert_allclose(pert.gradient["fuel"], [0, 0, 0.17 / 100], atol=1e-12)
    again = FakeSim()
    uq.perturbation_vs_mc(again, n_mc=300, out=out, chunk_size=100, resume=True)
    assert again.rows == 0


def test_simulator_evaluator_glue():
    sim = FakeSim()
    f = uq.simulator_evaluator(sim, ["X_D", "Z_D"], outputs=("cqi", "fuel", "success"), base={"F_T": 10.0})
    y = f(np.array([[1.0, -50.0], [9.0, -45.0]]))
    assert set(y) == {"cqi", "fuel", "success"}
    assert np.isfinite(y["cqi"][0]) and np.isnan(y["cqi"][1]) and np.isnan(y["success"][1])  # not ok: NaN
    targets, _ = sim.seen[0]
    assert targets[0, 1] == 0.0 and targets[0, 2] == -50.0
    assert y["fuel"][0] == pytest.approx(0.02 * 10.0)
    with pytest.raises(ValueError, match="shape"):
        f(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="controller"):
        uq.simulator_evaluator(sim, uq.noise_box())
    g = uq.simulator_evaluator(FakeSim(), ["X_D"], controller=FakePolicy(), observation_noise=2.0, seed=3)
    h = uq.simulator_evaluator(FakeSim(), ["X_D"], controller=FakePolicy(), observation_noise=2.0, seed=3)
    X = np.zeros((50, 1))
    np.testing.assert_array_equal(g(X)["cqi"], h(X)["cqi"])  # seeded noise
    assert np.ptp(g(X)["cqi"]) > 0


@pytest.mark.filterwarnings("ignore:output:UserWarning")
def test_cli_with_fake_sim(tmp_path, capsys):
    out = tmp_path / "cli"
    args = ["fixed-control", "--M", "16", "--out", str(out), "--chunk-size", "30", "--n-boot", "20",
            "--no-progress"]
    assert cli.main(args, sim=FakeSim()) == 0
    assert _nonempty(out / "sobol.json") and _nonempty(out / "sobol.png")
    assert "X_D" in capsys.readouterr().out
    again = FakeSim()
    cli.main([*args, "--resume"], sim=again)
    assert again.rows == 0
    assert cli.main(["active-noise", "--M", "8", "--out", str(tmp_path / "n"), "--n-boot", "0",
                     "--no-progress", "--no-plots"], sim=FakeSim(), controller=FakePolicy()) == 0
    assert not (tmp_path / "n" / "sobol.png").exists()
    assert uq.load_study(tmp_path / "n").inputs[0] == "noise_X_D"
    assert cli.main(["perturbation-vs-mc", "--n-mc", "50", "--out", str(tmp_path / "p"), "--no-progress",
                     "--no-plots"], sim=FakeSim()) == 0
    with pytest.raises(SystemExit):
        cli.main(["nonsense"])


def test_plots_written(tmp_path):
    from uq.functions import ishigami, ishigami_space
    from uq.plots import plot_perturbation_vs_mc, plot_scatter, plot_sobol

    d = uq.SaltelliDesign(ishigami_space(), 64, seed=0, full_space=None)
    res = uq.sobol(lambda X: {"a": ishigami(X), "b": X[:, 0]}, d, n_boot=20)
    p1 = plot_sobol(res, tmp_path / "s.png")
    p2 = plot_sobol(res, tmp_path / "s_clipped.png", clipped=True)
    p3 = plot_scatter(d.X_sub, d.names, res.data, tmp_path / "sc.png", output="a")
    pert = uq.perturbation(ishigami, [0.1, 0.2, 0.3], 0.3, 1e-4, space=ishigami_space(), full_space=None)
    mc = uq.monte_carlo(ishigami, [0.1, 0.2, 0.3], uq.Normal(0.3), 200, space=ishigami_space(),
                        full_space=None)
    p4 = plot_perturbation_vs_mc(pert, mc, tmp_path / "pm.png")
    p5 = plot_perturbation_vs_mc(pert, uq.load(mc.to_json(tmp_path / "mc.json")), tmp_path / "pm2.png")
    for p in (p1, p2, p3, p4, p5):
        assert _nonempty(p) and p.read_bytes()[:4] == b"\x89PNG"


def test_plot_workers_draw_what_this_process_draws(tmp_path, monkeypatch):
    from uq.functions import ishigami, ishigami_space
    from uq.plotjobs import PlotJobs, workers_for
    from uq.plots import plot_scatter, plot_sobol

    d = uq.SaltelliDesign(ishigami_space(), 64, seed=0, full_space=None)
    res = uq.sobol(lambda X: {"a": ishigami(X)}, d, n_boot=20)
    jobs = [("plot_sobol", (res,), tmp_path / "w_s.png", {}),
            ("plot_scatter", (d.X_sub, d.names, res.data), tmp_path / "w_sc.png", {"output": "a"})]
    with PlotJobs(2) as pj:
        assert pj.draw(jobs) == [tmp_path / "w_s.png", tmp_path / "w_sc.png"]
    # the same bytes as drawn here
    assert plot_sobol(res, tmp_path / "s.png").read_bytes() == (tmp_path / "w_s.png").read_bytes()
    assert (plot_scatter(d.X_sub, d.names, res.data, tmp_path / "sc.png", output="a").read_bytes()
            == (tmp_path / "w_sc.png").read_bytes())
    # a worker that died: its plots are drawn here, with a warning
    pj = PlotJobs(1)
    pj._procs[0].kill()
    pj._procs[0].wait()
    with pytest.warns(RuntimeWarning, match="plot worker failed"):
        pj.draw([("plot_sobol", (res,), tmp_path / "again.png", {})])
    assert (tmp_path / "again.png").read_bytes() == (tmp_path / "s.png").read_bytes()
    # workers only where cores are spare
    monkeypatch.setattr("os.cpu_count", lambda: 2)
    assert workers_for(4) == 0
    monkeypatch.setattr("os.cpu_count", lambda: 16)
    assert workers_for(4) == 4 and workers_for(20) == 14
