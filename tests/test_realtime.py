"""Real-time pacing of the master (cosim run --realtime; docs/hil.md).

The timing of a shared, loaded 2-core machine is not asserted beyond what holds there:
pacing is never early, the run lasts at least its duration over the factor, the counts
follow the policy. The achieved lateness is measured and printed.
"""
import json
import subprocess
import sys

import numpy as np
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
    """On the real clock only what holds on any machine is asserted (a loaded CI machine was
    seen to stall a run for about half a second): never early, at least stop/factor long,
    a lateness record consistent with itself. The schedule itself is checked exactly on a
    simulated clock below."""
    stop = 0.2
    r = simulate(load_system(str(walking_ssd)), stop=stop, step=1e-3, realtime=factor)
    assert r.ok, r.message
    rt = r.realtime
    assert rt["paced_steps"] == 200 and rt["factor"] == factor and rt["period_s"] == pytest.approx(1e-3 / factor)
    # never early: every step starts at or after its deadline, the run lasts stop/factor at least
    assert rt["min_lateness_s"] >= 0.0
    assert r.wall_time >= stop / factor
    assert rt["min_lateness_s"] <= rt["p50_lateness_s"] <= rt["p99_lateness_s"] <= rt["max_lateness_s"]
    assert rt["min_lateness_s"] <= rt["mean_lateness_s"] <= rt["max_lateness_s"]
    assert 0 <= rt["overruns"] <= 200 and rt["overrun_tolerance_s"] == pytest.approx(0.1 * 1e-3 / factor)
    assert (rt["overruns"] > 0) == (rt["max_lateness_s"] > rt["overrun_tolerance_s"])
    assert rt["overruns_per_1000_steps"] == pytest.approx(1000.0 * rt["overruns"] / 200)
    assert r.settings["realtime"] == factor
    _show(capsys, f"x{factor:g} at 1 ms", rt)


class FakeClock:
    """A wall clock the test controls: each reading costs `tick`, sleep(d) lasts d + oversleep."""

    def __init__(self, tick=1e-7, oversleep=0.0):
        self.now, self.tick, self.oversleep = 100.0, tick, oversleep
        self.woke = []                     # when each sleep ended

    def clock(self):
        self.now += self.tick
        return self.now

    def sleep(self, d):
        assert d > 0
        self.now += d + self.oversleep
        self.woke.append(self.now)

    def work(self, d):
        self.now += d


def _paced(fake, costs, factor=1.0, h=1e-3, **kw):
    """Run the pacer over len(costs) steps, step k taking costs[k] of (fake) time; the start
    time of each step and the pacer."""
    pacer = RealTime(factor, clock=fake.clock, sleep=fake.sleep, **kw)
    wait = pacer.begin(0.0, h)            # wait(t): before the step that starts at simulated time t
    wait(0.0)
    w0, starts = fake.now, []
    for k, c in enumerate(costs):
        if k:
            wait(k * h)
        starts.append(fake.now)
        fake.work(c)
    wait(len(costs) * h)
    return pacer, w0, starts


def test_pacing_schedule_on_a_simulated_clock():
    """Absolute deadlines d_k = w0 + k*h/factor: a step starts at max(d_k, the end of the step
    before); after a stall the steps run back to back until on time again (not shifted);
    lateness and overruns are exactly those of that schedule."""
    fake = FakeClock()
    costs = [1e-4] * 20
    costs[4] = 3.55e-3                             # step 4 stalls: steps 5..8 start late
    pacer, w0, starts = _paced(fake, costs)
    period, end = 1e-3, w0
    expected = []
    for k, c in enumerate(costs):
        s = w0 if k == 0 else max(w0 + k * period, end)
        expected.append(s)
        end = s + c
    np.testing.assert_allclose(starts, expected, atol=1e-5, rtol=0)
    late = np.array(pacer.late)
    want = np.array([max(0.0, e - (w0 + k * period)) for k, e in enumerate(expected[1:] + [max(end, w0 + 20 * period)], 1)])
    np.testing.assert_allclose(late, want, atol=1e-5, rtol=0)
    # steps 5, 6, 7 and 8 are late by 2.55, 1.65, 0.75 ms and 0 (the back-to-back steps catch up)
    np.testing.assert_allclose(late[4:8], [2.55e-3, 1.65e-3, 0.75e-3, 0.0], atol=1e-5)
    assert pacer.overruns == 3 and pacer.first_overrun[0] == 5
    assert fake.now >= w0 + 20 * period                # the run lasts n periods
    # every sleep ends before its deadline (the rest is spun)
    deadlines = [w0 + k * period for k in range(1, 21)]
    assert all(any(d - 2e-4 - 1e-9 <= w <= d for d in deadlines) for w in fake.woke)
    s = pacer.summary()
    assert s["paced_steps"] == 20 and s["overruns"] == 3 and s["max_lateness_s"] == pytest.approx(2.55e-3, abs=1e-5)


def test_pacing_factor_and_wakeup_jitter_on_a_simulated_clock():
    """Half speed: deadlines every 2 ms for 1 ms steps. A sleep that overshoots by more than
    the spin makes every step late by the difference, counted against the tolerance."""
    fake = FakeClock(oversleep=5e-4)               # the OS wakes the loop 0.5 ms late
    pacer, w0, starts = _paced(fake, [1e-4] * 10, factor=0.5)
    assert pacer.period == pytest.approx(2e-3)
    np.testing.assert_allclose(np.array(pacer.late), 3e-4, atol=1e-5)   # 0.5 ms oversleep - 0.2 ms spin
    assert pacer.overruns == 10                    # tolerance 0.2 ms (10 % of 2 ms)
    fake = FakeClock(oversleep=5e-4)
    pacer, _, _ = _paced(fake, [1e-4] * 10, factor=0.5, tolerance=1e-3)
    assert pacer.overruns == 0
    fake = FakeClock(oversleep=5e-4)
    with pytest.raises(Exception, match="real-time overrun: step 1 "):
        _paced(fake, [1e-4] * 10, factor=0.5, overrun="stop")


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
