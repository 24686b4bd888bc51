"""The sweep engine (legsea_tools.sweep) on REAL Dask: a LocalCluster with 2 worker processes and
a `dask scheduler` + `dask worker` pair started here on 127.0.0.1; no mocks.

Most cluster tests use a one-component probe FMU built here from a pythonfmu script (y = a*sin(t)
with switches that make a step fail or the whole process exit), so runs take milliseconds and the
worker-death path is a real os._exit inside a worker process. One test sweeps the walking FMUs.
"""
import json
import math
import os
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from legsea_tools import sweep as sw

from conftest import ensure_ended

PROBE = textwrap.dedent('''
    """Test-only FMU: y = a*sin(t); fail_at >= 0: do_step fails from then on; exit_at >= 0: the
    process exits (os._exit) in the step that reaches it; nan_at >= 0: y becomes NaN."""
    import math
    import os
    from pythonfmu import Fmi2Slave, Fmi2Causality, Fmi2Variability, Real

    class SweepProbe(Fmi2Slave):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.a = 1.0
            self.fail_at = -1.0
            self.exit_at = -1.0
            self.nan_at = -1.0
            self.y = 0.0
            for n in ("a", "fail_at", "exit_at", "nan_at"):
                self.register_variable(Real(n, causality=Fmi2Causality.parameter,
                                            variability=Fmi2Variability.tunable))
            self.register_variable(Real("y", causality=Fmi2Causality.output))

        def do_step(self, t, dt):
            tn = t + dt
            if 0 <= self.exit_at <= tn:
                os._exit(17)
            if 0 <= self.fail_at <= tn:
                return False
            self.y = float("nan") if 0 <= self.nan_at <= tn else self.a * math.sin(tn)
            return True
''')

SSD = '''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="probe"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:cosim="urn:legsea:cosim">
  <ssd:System name="probe">
    <ssd:Elements>
      <ssd:Component name="p" type="application/x-fmu-sharedlibrary" source="{fmu}">
        <ssd:Connectors><ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.0" stopTime="0.5">
    <ssd:Annotations><ssc:Annotation type="org.legsea.cosim">
      <cosim:Settings stepSize="0.01" algorithm="gauss-seidel"/>
    </ssc:Annotation></ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
'''


@pytest.fixture(scope="module")
def probe_ssd(tmp_path_factory):
    d = tmp_path_factory.mktemp("probe")
    script = d / "sweep_probe_slave.py"          # a unique module name (pythonfmu #228)
    script.write_text(PROBE)
    proc = subprocess.run([sys.executable, "-c", "import sys; from pythonfmu import FmuBuilder; "
                           "FmuBuilder.build_FMU(sys.argv[1], dest=sys.argv[2])", str(script), str(d)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    ssd = d / "probe.ssd"
    ssd.write_text(SSD.format(fmu="SweepProbe.fmu"))
    return ssd


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    """Dask's worker folders inside pytest's temp folder, not in /tmp."""
    import dask
    d = tmp_path_factory.mktemp("dask")
    with dask.config.set({"temporary-directory": str(d)}):
        yield d


@pytest.fixture(scope="module")
def cluster(scratch):
    c = sw.Cluster(workers=2)
    try:
        yield c
    finally:
        c.close()


def probe_cases(ssd, points, fixed=None, metrics=("max_abs:p.y", "rms:p.y@0.2:", "final:p.y"), series=False):
    import cosim
    spec = cosim.load_system(str(ssd))
    cases = sw.build_cases(spec, points, fixed or {}, {}, list(metrics), 2.0, series)
    return spec, cases


# ----------------------------------------------------------------------------- parsing and design

def test_grid_specs():
    assert sw.parse_grid("plant.D=0.2:2.0:10")[1] == pytest.approx(list(np.linspace(0.2, 2.0, 10)), abs=1e-15)
    assert sw.parse_grid("plant.D=0.2:2.0:10")[1][-1] == 2.0
    assert sw.parse_grid("controller.gamma_r=500,1000,2000") == ("controller.gamma_r", [500.0, 1000.0, 2000.0])
    assert sw.parse_grid("controller.derivative_mode=model,difference")[1] == ["model", "difference"]
    assert sw.parse_grid("step=1e-3,2e-3")[1] == [1e-3, 2e-3]
    lg = sw.parse_grid("controller.gamma_r=100:10000:3:log")[1]
    assert lg == pytest.approx([100.0, 1000.0, 10000.0])
    for bad in ("plant.D", "plant.D=1:2", "plant.D=1:2:x", "plant.D=1:2:0", "D=1,2", "plant.D=1,1",
                "plant.D=-1:2:3:log"):
        with pytest.raises(sw.SweepError):
            sw.parse_grid(bad)


def test_design_is_the_product_of_the_grids_times_the_draws():
    g = [("a.x", [1.0, 2.0]), ("b.y", ["p", "q", "r"])]
    pts = sw.design(g)
    assert len(pts) == 6 and pts[0] == {"a.x": 1.0, "b.y": "p"} and pts[-1] == {"a.x": 2.0, "b.y": "r"}
    s = [("c.z", sw.parse_sample("c.z=uniform(0,1)")[1])]
    pts = sw.design(g, s, n=4, seed=3)
    assert len(pts) == 24
    # the same draws at every grid point (common random numbers)
    assert [p["c.z"] for p in pts[:4]] == [p["c.z"] for p in pts[4:8]]
    with pytest.raises(sw.SweepError):
        sw.design([("a.x", [1.0])], [("a.x", s[0][1])], n=2)


def test_samples_follow_their_distributions_and_the_seed():
    d = [("m.a", sw.parse_sample("m.a=normal(2,0.2)")[1]), ("m.b", sw.parse_sample("m.b=uniform(0.25,1.0)")[1]),
         ("m.c", sw.parse_sample("m.c=loguniform(10,1000)")[1])]
    pts = sw.design((), d, n=4000, seed=1)
    a = np.array([p["m.a"] for p in pts])
    b = np.array([p["m.b"] for p in pts])
    c = np.array([p["m.c"] for p in pts])
    assert abs(a.mean() - 2.0) < 0.02 and abs(a.std() - 0.2) < 0.01
    assert b.min() >= 0.25 and b.max() <= 1.0 and abs(b.mean() - 0.625) < 0.01
    assert abs(np.log(c).mean() - np.log(100.0)) < 0.05
    assert sw.design((), d, n=5, seed=1) == sw.design((), d, n=5, seed=1)
    assert sw.design((), d, n=5, seed=1) != sw.design((), d, n=5, seed=2)
    for bad in ("m.a=normal(2)", "m.a=gauss(1,2)", "m.a=uniform(2,1)", "m.a=normal(1,-1)", "m.a=uniform(a,b)"):
        with pytest.raises(sw.SweepError):
            sw.parse_sample(bad)


def test_latin_hypercube_puts_one_draw_in_each_stratum():
    d = [("m.a", sw.Distribution("uniform", (0.0, 1.0))), ("m.b", sw.Distribution("uniform", (0.0, 10.0)))]
    n = 50
    pts = sw.design((), d, n=n, seed=7, method="lhs")
    for name, width in (("m.a", 1.0), ("m.b", 10.0)):
        strata = sorted(int(p[name] / width * n) for p in pts)
        assert strata == list(range(n))
    rnd = sw.design((), d, n=n, seed=7, method="random")
    assert sorted(int(p["m.a"] * n) for p in rnd) != list(range(n))   # plain draws clump


def test_generic_metrics_with_windows():
    t = np.linspace(0.0, 4.0, 401)
    df = pd.DataFrame({"time": t, "a.y": np.sin(t), "a.z": 0.5 * np.sin(t)})
    after = t >= 2.0 - 1e-12
    assert sw.parse_metric("max_abs:a.y").compute(df) == pytest.approx(1.0, abs=1e-4)
    assert sw.parse_metric("rms:a.y@2:").compute(df) == pytest.approx(np.sqrt(np.mean(np.sin(t[after]) ** 2)))
    assert sw.parse_metric("mean:a.y@1:3").compute(df) == pytest.approx(np.mean(np.sin(t[(t >= 1) & (t <= 3)])))
    assert sw.parse_metric("final:a.y").compute(df) == pytest.approx(np.sin(4.0))
    assert sw.parse_metric("max_abs:a.y-a.z@2:").compute(df) == pytest.approx(np.max(np.abs(0.5 * np.sin(t[after]))))
    assert sw.parse_metric("range:a.y").compute(df) == pytest.approx(1.0 - np.sin(4.0), abs=1e-4)
    assert math.isnan(sw.parse_metric("max:a.y@5:").compute(df))
    for bad in ("foo:a.y", "max_abs", "max_abs:a.y@x:", "max_abs:a.y@3:1", "max_abs:a.y-"):
        with pytest.raises(sw.SweepError):
            sw.parse_metric(bad)


def test_keys_change_with_every_input_of_a_run():
    base = dict(fingerprint="f", settings={"stop": 1.0}, overrides={"p.a": 1.0}, metrics=["max_abs:p.y"],
                transient=2.0, series=False)
    k = sw.case_key(**base)
    assert k == sw.case_key(**base)
    for change in ({"fingerprint": "g"}, {"settings": {"stop": 1.5}}, {"overrides": {"p.a": 1.0000001}},
                   {"metrics": ["rms:p.y"]}, {"transient": 1.0}, {"series": True}):
        assert sw.case_key(**{**base, **change}) != k


# ----------------------------------------------------------------------------- LocalCluster, 2 worker processes

def test_local_cluster_runs_fails_and_resumes(probe_ssd, cluster, tmp_path):
    pts = [{"p.a": a} for a in (0.5, 1.0, 2.0)] + [{"p.a": 3.0, "p.fail_at": 0.2}, {"p.a": 1.0, "p.nan_at": 0.3}]
    spec, cases = probe_cases(probe_ssd, pts)
    assert cluster.n_workers == 2
    out = tmp_path / "sweep"
    r = sw.run_sweep(cases, sw.FmuRunner({"system": spec}), metrics=["max_abs:p.y", "rms:p.y@0.2:", "final:p.y"],
                     out=out, cluster=cluster, progress=False)
    df = r.table
    assert list(df["index"]) == [0, 1, 2, 3, 4] and r.ran == 5
    assert list(df["status"]) == ["ok", "ok", "ok", "failed", "failed"]
    t = np.arange(0, 51) * 0.01
    for a, row in zip((0.5, 1.0, 2.0), df.itertuples()):
        assert df.loc[row.Index, "max_abs:p.y"] == pytest.approx(a * np.max(np.abs(np.sin(t))), rel=1e-12)
        assert df.loc[row.Index, "final:p.y"] == pytest.approx(a * np.sin(0.5), rel=1e-12)
        assert df.loc[row.Index, "rms:p.y@0.2:"] == pytest.approx(a * np.sqrt(np.mean(np.sin(t[20:]) ** 2)),
                                                                 rel=1e-12)
    assert "fmi2DoStep" in df.loc[3, "message"] and "t=0.19" in df.loc[3, "message"]
    assert df.loc[4, "message"].startswith("diverged: non-finite values from t=0.3")
    assert set(df["worker"]) <= set(cluster.client.scheduler_info()["workers"])
    assert (out / "runs.parquet").is_file() and (out / "runs.csv").is_file()
    pd.testing.assert_frame_equal(pd.read_parquet(out / "runs.parquet"), df)
    # resume: the same cases into the same folder run nothing and give the same table
    again = sw.run_sweep(cases, sw.FmuRunner({"system": spec}), metrics=["max_abs:p.y"], out=out,
                         cluster=cluster, progress=False)
    assert again.ran == 0 and again.skipped == 5
    pd.testing.assert_frame_equal(again.table, df)
    # a new case is the only one run
    _, more = probe_cases(probe_ssd, pts + [{"p.a": 4.0}])
    third = sw.run_sweep(more, sw.FmuRunner({"system": spec}), metrics=["max_abs:p.y"], out=out,
                         cluster=cluster, progress=False)
    assert third.ran == 1 and len(third.table) == 6


def test_same_seed_same_table(probe_ssd, cluster, tmp_path):
    pts = sw.design([("p.fail_at", [-1.0, 0.25])], [("p.a", sw.Distribution("normal", (1.0, 0.3)))], n=4, seed=11,
                    method="lhs")
    spec, cases = probe_cases(probe_ssd, pts)
    tabs = [sw.run_sweep(cases, sw.FmuRunner({"system": spec}), metrics=["max_abs:p.y"], out=tmp_path / f"r{i}",
                         cluster=cluster, seed=11, progress=False).table for i in range(2)]
    assert len(tabs[0]) == 8 and (tabs[0]["status"] == "failed").sum() == 4
    drop = list(sw.TIMING_COLUMNS)
    pd.testing.assert_frame_equal(tabs[0].drop(columns=drop), tabs[1].drop(columns=drop))
    pts2 = sw.design([("p.fail_at", [-1.0, 0.25])], [("p.a", sw.Distribution("normal", (1.0, 0.3)))], n=4,
                     seed=12, method="lhs")
    assert [p["p.a"] for p in pts2] != [p["p.a"] for p in pts]


def test_a_worker_that_dies_is_retried_once_then_recorded_failed(probe_ssd, cluster, tmp_path):
    spec, cases = probe_cases(probe_ssd, [{"p.a": 1.0}, {"p.a": 2.0, "p.exit_at": 0.1}, {"p.a": 3.0}],
                              metrics=["max_abs:p.y"])
    r = sw.run_sweep(cases, sw.FmuRunner({"system": spec}), metrics=["max_abs:p.y"], out=tmp_path,
                     cluster=cluster, progress=False)
    df = r.table
    assert list(df["status"]) == ["ok", "failed", "ok"]
    assert "worker process died" in df.loc[1, "message"] and "KilledWorker" in df.loc[1, "message"]
    assert "on 2 different workers" in df.loc[1, "message"]          # the first try and one retry
    assert df.loc[2, "max_abs:p.y"] == pytest.approx(3.0 * np.sin(0.5), rel=1e-12)
    cluster.client.wait_for_workers(2, timeout=60)      # the nannies restarted the dead workers


def test_series_are_written_per_run(probe_ssd, cluster, tmp_path):
    spec, cases = probe_cases(probe_ssd, [{"p.a": 1.0}, {"p.a": 2.0}], metrics=["final:p.y"], series=True)
    r = sw.run_sweep(cases, sw.FmuRunner({"system": spec}), metrics=["final:p.y"], out=tmp_path,
                     cluster=cluster, series=True, progress=False)
    s = pd.read_parquet(tmp_path / "series" / f"{r.table.loc[1, 'key']}.parquet")
    assert list(s.columns) == ["time", "p.y"] and len(s) == 51
    np.testing.assert_allclose(s["p.y"], 2.0 * np.sin(s["time"]), rtol=1e-12)


def test_walking_sweep_reports_the_walking_metrics(walking_ssd, cluster, tmp_path, monkeypatch):
    import tempfile
    import cosim
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))     # the reference run's unzipped FMUs
    spec = cosim.load_system(str(walking_ssd))
    pts = sw.design([("plant.D", [0.5, 1.0])])
    cases = sw.build_cases(spec, pts, {}, {"stop": 0.6}, ["walking", "max_abs:controller.e1@0.3:"], 0.3)
    r = sw.run_sweep(cases, sw.FmuRunner({"system": spec}), metrics=["walking", "max_abs:controller.e1@0.3:"],
                     transient=0.3, out=tmp_path, cluster=cluster, progress=False)
    df = r.table
    assert list(df["status"]) == ["ok", "ok"]
    ref = cosim.simulate(spec, stop=0.6, overrides={"plant.D": 1.0}).df
    from legsea_tools.analysis import metrics
    m = metrics(ref, 0.3)
    for k, v in m.items():
        assert df.loc[1, k] == pytest.approx(v, rel=1e-12, abs=0.0, nan_ok=True), k
    assert df.loc[1, "max_abs:controller.e1@0.3:"] == pytest.approx(
        np.max(np.abs(ref["controller.e1"][ref["time"] >= 0.3 - 1e-12])), rel=1e-12)
    assert df.loc[0, "max_abs_e1_after"] != df.loc[1, "max_abs_e1_after"]
    pngs = sw.plots(df, tmp_path, ["plant.D"], [])
    assert pngs and all(p.stat().st_size > 1000 for p in pngs)


def test_cli_sweep_bad_input_is_one_line(probe_ssd, capsys, tmp_path, monkeypatch):
    from cosim.cli import main
    monkeypatch.chdir(tmp_path)                   # the default output folder is under results/
    assert main(["sweep", str(probe_ssd), "--grid", "p.b=1,2"]) == 2
    err = capsys.readouterr().err
    assert "has no variable 'b'" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert main(["sweep", str(probe_ssd), "--metrics", "max_abs:p.q"]) == 2
    assert "not an output" in capsys.readouterr().err
    assert main(["sweep", str(probe_ssd), "--workers", "0"]) == 2
    assert "--workers must be at least 1" in capsys.readouterr().err
    assert not (tmp_path / "results").exists()    # a refused sweep leaves no output folder


# ----------------------------------------------------------------------------- external scheduler + worker

def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_port(port: int, procs, timeout: float = 30.0) -> None:
    t0 = time.time()
    while time.time() - t0 < timeout:
        if any(p.poll() is not None for p in procs):
            raise RuntimeError("a dask process exited early")
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise TimeoutError(f"nothing listening on 127.0.0.1:{port}")


def test_cli_sweep_on_a_dask_scheduler_and_worker_started_as_processes(probe_ssd, tmp_path, capsys):
    from cosim.cli import main
    port = _free_port()
    dask_bin = Path(sys.executable).parent / "dask"
    env = dict(os.environ, DASK_TEMPORARY_DIRECTORY=str(tmp_path / "scratch"))
    procs = []
    try:
        procs.append(subprocess.Popen([str(dask_bin), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                       "--dashboard-address", "127.0.0.1:0"], env=env, cwd=tmp_path,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        _wait_port(port, procs)
        wdir = tmp_path / "worker"
        wdir.mkdir()
        procs.append(subprocess.Popen([str(dask_bin), "worker", f"tcp://127.0.0.1:{port}", "--host", "127.0.0.1",
                                       "--nworkers", "1", "--nthreads", "1", "--dashboard-address", "127.0.0.1:0",
                                       "--local-directory", str(wdir)], env=env, cwd=wdir,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        out = tmp_path / "out"
        args = ["sweep", str(probe_ssd), "--grid", "p.a=1:3:3", "--grid", "p.fail_at=-1,0.3",
                "--metrics", "final:p.y", "--scheduler", f"tcp://127.0.0.1:{port}", "--out", str(out), "--upload"]
        assert main(args) == 0
        df = pd.read_parquet(out / "runs.parquet")
        assert len(df) == 6 and list(df["status"]) == ["ok", "failed"] * 3
        assert list(df["p.a"]) == [1.0, 1.0, 2.0, 2.0, 3.0, 3.0]
        np.testing.assert_allclose(df.loc[df["status"] == "ok", "final:p.y"], np.array([1, 2, 3]) * np.sin(0.5),
                                   rtol=1e-12)
        assert df["worker"].str.startswith("tcp://127.0.0.1:").all()
        assert (out / "summary.md").is_file() and "failed: 3" in (out / "summary.md").read_text()
        assert (out / "final_p.y_vs_p.a.png").stat().st_size > 1000          # metric vs parameter
        assert (out / "heatmap_final_p.y.png").stat().st_size > 1000         # two grid parameters
        capsys.readouterr()
        assert main(args) == 0                                  # resumed: nothing runs
        assert "6 of 6 runs already done" in capsys.readouterr().err
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_stability_cells_on_the_engine_match_the_direct_loop(cluster, tmp_path):
    from legsea_tools import stability
    cases = [c for c in stability.grid_cases(2.5) if c.params["step"] in (1e-3, 2e-2)
             and c.params["controller.derivative_mode"] == "model"]
    assert len(stability.grid_cases(2.5)) == 96 and len(cases) == 4
    r = sw.run_sweep(cases, sw.FunctionRunner(stability.in_process_case, "loop"), metrics=[stability.METRIC],
                     out=tmp_path, cluster=cluster, progress=False)
    for c, (_, row) in zip(cases, r.table.iterrows()):
        p = c.params
        ok, worst = stability.run_in_process(p["step"], p["controller.derivative_mode"], p["algorithm"], 2.5, 0.1)
        assert stability.stable(row, 0.1) == ok
        if ok:
            assert row[stability.METRIC] == pytest.approx(worst, rel=1e-12)
    assert not stability.stable(r.table.iloc[-1], 0.1)        # 20 ms, Jacobi: diverges


# ----------------------------------------------------------------------------- sizing and folders

def test_latin_hypercube_strata_are_permuted_independently_per_column():
    """One permutation shared by the columns puts draw i in stratum p(i) of every column:
    perfectly rank-correlated columns, which sorting each column (above) does not see."""
    d = [(f"m.x{j}", sw.Distribution("uniform", (0.0, 1.0))) for j in range(3)]
    n = 50
    pts = sw.design((), d, n=n, seed=7, method="lhs")
    ranks = [np.argsort(np.argsort([p[f"m.x{j}"] for p in pts])) for j in range(3)]
    for a in range(3):
        for b in range(a + 1, 3):
            rho = np.corrcoef(ranks[a], ranks[b])[0, 1]          # Spearman's rank correlation
            assert abs(rho) < 0.5, (a, b, rho)                    # independent: sd 1/sqrt(49) = 0.14


def test_a_design_over_the_limit_is_refused_with_its_numbers_before_any_draw():
    grids = [(f"m.g{j}", list(range(100))) for j in range(5)]               # 10^10 points
    assert sw.design_size(grids) == 10 ** 10
    with pytest.raises(sw.SweepError, match=r"10,000,000,000 runs \(m\.g0\[100\] x m\.g1\[100\]"):
        sw.design(grids)
    samples = [("m.a", sw.Distribution("uniform", (0.0, 1.0)))]
    with pytest.raises(sw.SweepError, match=r"1,000,000,000 runs \(1000000000 draws\).*--max-runs"):
        sw.design((), samples, n=10 ** 9)                    # refused before a 10^9 matrix is drawn
    # just over the limit too, and just at it is fine
    over = [("m.a", list(range(sw.MAX_RUNS + 1)))]
    with pytest.raises(sw.SweepError, match=f"{sw.MAX_RUNS + 1:,} runs"):
        sw.design(over)
    assert len(sw.design([("m.a", list(range(sw.MAX_RUNS)))])) == sw.MAX_RUNS
    assert sw.check_size(grids, max_runs=0) == 10 ** 10           # 0 = no limit
    assert sw.design_size([("m.a", [1, 2, 3])], samples, n=7) == 21


def test_workers_are_refused_past_four_per_core_and_warned_past_the_cores():
    said = []
    sw.check_workers(2, cores=2, log=said.append)
    assert said == []
    sw.check_workers(3, cores=2, log=said.append)
    assert len(said) == 1 and "--workers 3 exceeds the 2 cores" in said[0]
    sw.check_workers(8, cores=2, log=said.append)
    with pytest.raises(sw.SweepError, match=r"--workers 9: .*\(2 cores here: at most 8\)"):
        sw.check_workers(9, cores=2)
    with pytest.raises(sw.SweepError, match="at least 1"):
        sw.check_workers(0, cores=2)
    with pytest.raises(sw.SweepError, match=r"--workers \d+: more than 4 worker processes per core"):
        sw.Cluster(workers=1000 * (os.cpu_count() or 1))        # refused before any process starts


def test_a_grid_and_a_monte_carlo_of_one_system_get_folders_of_their_own():
    """The README's grid and Monte Carlo commands, without --out, do not meet in one folder."""
    g = sw.default_out("scenarios/walking.ssd", ["plant.D", "controller.gamma_r"])
    mc = sw.default_out("scenarios/walking.ssd", [], ["plant.m", "plant.D"])
    assert g == Path("results/sweep/walking-plant.D-controller.gamma_r")
    assert mc == Path("results/sweep/walking-mc-plant.m-plant.D")
    assert sw.default_out("x/probe.ssd") == Path("results/sweep/probe")
    long = sw.default_out("s.ssd", [f"component.parameter_{i}" for i in range(10)])
    assert len(long.name) <= 100 and long != sw.default_out("s.ssd", [f"component.parameter_{i}" for i in range(11)])


def test_a_value_both_fixed_and_swept_is_an_error():
    with pytest.raises(sw.SweepError, match="plant.D: both fixed and swept"):
        sw.build_cases(None, [{"plant.D": 1.0}, {"plant.D": 2.0}], {"plant.D": 3.0}, {}, [], 0.0,
                       fingerprint="x")


def test_a_folder_holding_another_study_is_refused_the_same_design_resumes(tmp_path):
    grid = {"system": "/s.ssd", "grid": {"p.a": [1.0, 2.0]}, "sample": {}, "samples": 0}
    mc = {"system": "/s.ssd", "grid": {}, "sample": {"p.a": "uniform(1.0, 2.0)"}, "samples": 5}
    out = tmp_path / "sweep"
    sw.claim_folder(out, "cosim sweep", grid)
    assert json.loads((out / sw.STUDY_FILE).read_text())["design"] == grid
    sw.claim_folder(out, "cosim sweep", dict(grid))                           # the same: resume
    with pytest.raises(sw.SweepError, match=r"holds another study \(grid: \{\"p.a\": \[1.0, 2.0\]\} there, \{\} here\)"):
        sw.claim_folder(out, "cosim sweep", mc)
    with pytest.raises(sw.SweepError, match="written by cosim sweep, not cosim study"):
        sw.claim_folder(out, "cosim study", grid)
    # a folder with a study's files but no study.json (written before it existed, or by hand)
    old = tmp_path / "old"
    old.mkdir()
    (old / "done.jsonl").write_text("")
    with pytest.raises(sw.SweepError, match="holds another study"):
        sw.claim_folder(old, "cosim sweep", grid)
    # ... unless its sweep.json describes the same design
    (old / "sweep.json").write_text(json.dumps({**grid, "runs": 2, "workers": 2}))
    sw.claim_folder(old, "cosim sweep", grid)


def test_the_cluster_keeps_daskss_scratch_space_in_its_own_folder_and_removes_it(tmp_path, monkeypatch):
    import tempfile
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    c = sw.Cluster(workers=1)
    try:
        assert Path(c.scratch).parent == tmp_path
        assert c.n_workers == 1
        assert (Path(c.scratch) / "dask-scratch-space").is_dir()
    finally:
        c.close()
    assert list(tmp_path.iterdir()) == []          # no dask-scratch-space/, no cosim-dask-*


def test_cli_sweep_refuses_a_folder_of_another_study_and_fixed_and_swept(probe_ssd, cluster, capsys, tmp_path):
    from cosim.cli import main
    address = cluster.client.scheduler.address
    out = tmp_path / "shared"
    base = ["sweep", str(probe_ssd), "--scheduler", address, "--no-plots", "--out", str(out)]
    assert main(base + ["--grid", "p.a=1,2"]) == 0
    capsys.readouterr()
    assert main(base + ["--sample", "p.a=uniform(1,2)", "--samples", "3"]) == 2
    err = capsys.readouterr().err
    assert "holds another study" in err and len(err.strip().splitlines()) == 1
    assert len((out / "done.jsonl").read_text().splitlines()) == 2           # untouched
    assert main(base + ["--grid", "p.a=1,2"]) == 0                            # the same: resumed
    assert "2 of 2 runs already done" in capsys.readouterr().err
    assert main(base + ["--set", "p.a=3", "--grid", "p.a=1,2"]) == 2
    assert "p.a: both fixed (--set) and swept" in capsys.readouterr().err
    assert main(base + ["--grid", "p.a=0:1:400", "--grid", "p.fail_at=0:1:400"]) == 2
    assert "160,000 runs (p.a[400] x p.fail_at[400])" in capsys.readouterr().err
    assert main(["sweep", str(probe_ssd), "--workers", "100000", "--out", str(tmp_path / "w")]) == 2
    assert "--workers 100000: more than 4 worker processes per core" in capsys.readouterr().err
    assert not (tmp_path / "w").exists()


@pytest.mark.parametrize("args, expected", [
    (["--grid", "step=0,1e-3"], "run settings stop=1.0, step=0.0: `step` must be positive, got 0.0"),
    (["--grid", "stop=-1,1"], "run settings stop=-1.0: `stop` must be greater than `start`"),
    (["--grid", "algorithm=foo,jacobi"], "run settings stop=1.0, algorithm='foo': `algorithm` must be one of"),
    (["--step", "0"], "`step` must be positive, got 0.0"),
    (["--output-interval", "5"], "`output_interval` (5.0) is longer than the run"),
    (["--transient", "-1"], "--transient must be a finite number of seconds >= 0, got -1.0"),
    (["--transient", "nan"], "--transient must be a finite number of seconds >= 0, got nan"),
    (["--max-runs", "-1"], "--max-runs must be >= 0 (0 = no limit), got -1"),
    (["--out", "notes.txt"], "--out 'notes.txt' exists and is not a folder"),
    (["--out", "/dev/null"], "--out '/dev/null' exists and is not a folder"),
    (["--out", "notes.txt/sub"], "--out 'notes.txt/sub': cannot create the folder (Not a directory)"),
], ids=["grid-step-0", "grid-stop-before-start", "grid-unknown-algorithm", "step-0", "interval-longer-than-run",
        "transient-negative", "transient-nan", "max-runs-negative", "out-a-file", "out-dev-null", "out-under-a-file"])
def test_cli_sweep_refuses_bad_values_and_outputs_before_running(probe_ssd, capsys, tmp_path, monkeypatch, args,
                                                                 expected):
    # before: the settings ran and every row failed (exit 1) or the sweep went on (exit 0); the
    # output paths were an internal error (exit 3, FileExistsError)
    from cosim.cli import main
    monkeypatch.chdir(tmp_path)
    (tmp_path / "notes.txt").write_text("my notes")
    rc = main(["sweep", str(probe_ssd), "--grid", "p.a=1,2", "--stop", "1", *args])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert expected in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "results").exists()
    assert (tmp_path / "notes.txt").read_text() == "my notes"


@pytest.mark.parametrize("sig", ["SIGHUP", "SIGUSR1"])
def test_a_sweep_ended_by_sighup_writes_the_table_of_what_is_done(probe_ssd, tmp_path, sig):
    # before: SIGHUP (the terminal closed) killed the sweep: done.jsonl without runs.parquet/csv
    import signal
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "cosim", "sweep", str(probe_ssd), "--grid", "p.a=1:2:400",
                          "--stop", "20", "--workers", "1", "--no-plots", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=dict(os.environ, TMPDIR=str(tmp_path)))
    try:
        done = out / "done.jsonl"
        t0 = time.time()
        while time.time() - t0 < 120 and not (done.is_file() and len(done.read_text().splitlines()) >= 2):
            assert p.poll() is None, p.stderr.read()
            time.sleep(0.2)
        p.send_signal(getattr(signal, sig))
        _, err = p.communicate(timeout=120)
    finally:
        ensure_ended(p)
    assert p.returncode == 130, err
    assert "cosim: interrupted" in err and "Traceback" not in err
    table = pd.read_parquet(out / "runs.parquet")
    assert 2 <= len(table) < 400 and len(table) == len(done.read_text().splitlines())
    assert len(pd.read_csv(out / "runs.csv")) == len(table)
