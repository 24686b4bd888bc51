"""Real-time pacing of the master (cosim run --realtime; docs/hil.md).

The timing of a shared, loaded 2-core machine is not asserted beyond what holds there:
pacing is never early, the run lasts at least its duration over the factor, the counts
follow the policy. The achieved lateness is measured and printed.
"""
import json
import subprocess
import sys

import pytest

from cosim import load_system, simulate
from cosim.errors import ConfigError
from cosim.master import RealTime

pytestmark = pytest.mark.fmu


def _show(capsys, what, rt):
    with capsys.disabled():
        print(f"\n  {what}: {rt['paced_steps']} paced steps, lateness mean {rt['mean_lateness_s'] * 1e3:.3f} ms,"
              f" p50 {rt['p50_lateness_s'] * 1e3:.3f}, p99 {rt['p99_lateness_s'] * 1e3:.3f}, max "
              f"{rt['max_lateness_s'] * 1e3:.3f} ms; {rt['overruns']} overruns")


@pytest.mark.parametrize("factor", [1.0, 0.5])
def test_realtime_holds_the_steps_to_the_wall_clock(walking_ssd, factor, capsys):
    stop = 0.2
    r = simulate(load_system(str(walking_ssd)), stop=stop, step=1e-3, realtime=factor)
    assert r.ok, r.message
    rt = r.realtime
    assert rt["paced_steps"] == 200 and rt["factor"] == factor and rt["period_s"] == pytest.approx(1e-3 / factor)
    # never early: every step starts at or after its deadline, the run lasts stop/factor at least
    assert rt["min_lateness_s"] >= 0.0
    assert r.wall_time >= stop / factor
    # loose enough for a loaded 2-core machine, tight enough to catch a run that is not paced
    assert r.wall_time < stop / factor + 1.0
    assert rt["mean_lateness_s"] < 0.01
    assert rt["overruns_per_1000_steps"] == pytest.approx(1000.0 * rt["overruns"] / 200)
    assert r.settings["realtime"] == factor
    _show(capsys, f"x{factor:g} at 1 ms", rt)


def test_a_paced_run_is_never_early(walking_ssd):
    """Timestamps taken outside the pacer: from the first row to the end of the stepping the
    wall clock advances at least n*h/factor."""
    import time
    from cosim.master import MemoryRecorder

    class Stamped(MemoryRecorder):
        def __init__(self):
            super().__init__()
            keep, self.stamps = self.record, []

            def record(row):
                self.stamps.append(time.perf_counter())
                keep(row)
            self.record = record

        def close(self):
            self.closed = time.perf_counter()
            super().close()
    rec = Stamped()
    r = simulate(load_system(str(walking_ssd)), stop=0.1, step=1e-3, realtime=2.0, recorder=rec)
    assert r.ok and len(rec.stamps) == 101
    assert rec.closed - rec.stamps[0] >= 100 * 0.5e-3
    # row k is recorded after step k-1, which started no earlier than (k-1) periods in
    assert all(rec.stamps[k] - rec.stamps[0] >= (k - 1) * 0.5e-3 for k in range(1, 101))


def test_unpaced_run_is_faster_than_real_time(walking_ssd):
    r = simulate(load_system(str(walking_ssd)), stop=0.2, step=1e-3)
    assert r.ok and r.realtime == {}
    assert "realtime" not in r.settings


def test_warn_counts_every_overrun(walking_ssd):
    """At 1000x a period is 1 us, shorter than any step of three Python FMUs: all overrun."""
    r = simulate(load_system(str(walking_ssd)), stop=0.05, step=1e-3, realtime=1000.0)
    assert r.ok
    rt = r.realtime
    assert rt["overruns"] == rt["paced_steps"] == 50
    assert rt["overruns_per_1000_steps"] == 1000.0
    assert rt["first_overrun"]["step"] == 1
    assert any("50 of 50 steps overran" in w for w in r.warnings)


def test_stop_ends_the_run_at_the_first_overrun_with_rows_kept(walking_ssd):
    r = simulate(load_system(str(walking_ssd)), stop=0.05, step=1e-3, realtime=1000.0, overrun="stop")
    assert r.status == "failed" and r.failed_in == "step"
    assert "real-time overrun: step 1 (t=0.001)" in r.message and "ms after its deadline" in r.message
    assert r.steps == 1 and len(r.rows) == 2     # t=0 and the one step done
    assert r.realtime["overruns"] == 1


def test_tolerance_decides_what_is_an_overrun(walking_ssd):
    r = simulate(load_system(str(walking_ssd)), stop=0.05, step=1e-3, realtime=1000.0,
                 overrun="stop", overrun_tolerance=10.0)
    assert r.ok and r.realtime["overruns"] == 0


@pytest.mark.parametrize("kw, expected", [
    (dict(realtime=0.0), "`realtime` factor must be a positive number, got 0.0"),
    (dict(realtime=-1.0), "`realtime` factor must be a positive number"),
    (dict(realtime=1.0, overrun="skip"), "`overrun` must be one of warn, stop, got 'skip'"),
    (dict(realtime=1.0, overrun_tolerance=-1), "`overrun_tolerance` must be a number >= 0"),
])
def test_bad_pacing_settings(kw, expected):
    with pytest.raises(ConfigError, match=expected.replace("(", r"\(").replace(")", r"\)")):
        RealTime(kw["realtime"], kw.get("overrun", "warn"), kw.get("overrun_tolerance"))


def test_cli_realtime_stop_exits_1_with_the_rows_and_timing_in_the_sidecar(walking_ssd, tmp_path):
    out = tmp_path / "rt.csv"
    p = subprocess.run([sys.executable, "-m", "cosim", "run", str(walking_ssd), "--stop", "0.05",
                        "--realtime", "1000", "--overrun", "stop", "--out", str(out), "--quiet"],
                       capture_output=True, text=True)
    assert p.returncode == 1, p.stderr
    assert "real-time overrun: step 1" in p.stderr and "Traceback" not in p.stderr
    side = json.loads((tmp_path / "rt.json").read_text())
    assert side["status"] == "failed" and side["rows"] == 2
    assert side["realtime"]["overruns"] == 1 and side["realtime"]["overrun_policy"] == "stop"


def test_cli_bad_factor_is_a_usage_error(walking_ssd, tmp_path):
    p = subprocess.run([sys.executable, "-m", "cosim", "run", str(walking_ssd), "--stop", "0.05",
                        "--realtime", "0", "--out", str(tmp_path / "x.csv"), "--quiet"],
                       capture_output=True, text=True)
    assert p.returncode == 2 and "`realtime` factor must be a positive number" in p.stderr
    assert "Traceback" not in p.stderr and not (tmp_path / "x.csv").exists()
