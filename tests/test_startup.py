"""Start-up of systems with many instances: progress on stderr while it takes long (silenced by
--quiet), and the parts of the start-up that grew faster than the number of instances."""
import os
import random
import subprocess
import sys
from types import SimpleNamespace as NS

from cosim import load_system, simulate
from cosim.graph import stepping_order
from cosim.util import StartupProgress

HEAD = '''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="many"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
  <ssd:System name="many"><ssd:Elements>'''


def _many(tmp_path, fmu, n):
    el = "".join(f'<ssd:Component name="s{i}" source="{fmu}"/>' for i in range(n))
    p = tmp_path / "many.ssd"
    p.write_text(HEAD + el + "</ssd:Elements></ssd:System></ssd:SystemStructureDescription>")
    return p


def _run(tmp_path, ssd, *extra, after="0"):
    env = dict(os.environ, TMPDIR=str(tmp_path), COSIM_STARTUP_PROGRESS_AFTER=after)
    return subprocess.run([sys.executable, "-m", "cosim", "run", str(ssd), "--stop", "0.01", "--step", "0.001",
                           "--out", str(tmp_path / "r.csv"), *extra],
                          capture_output=True, text=True, env=env, timeout=120)


def test_a_long_start_up_shows_progress_and_quiet_silences_it(built_fmus, tmp_path):
    # 40 instances of the C SignalSource; the master's threshold (1 s) set to 0 so that this
    # small start-up counts as a long one
    ssd = _many(tmp_path, built_fmus / "SignalSourceNative.fmu", 40)
    p = _run(tmp_path, ssd)
    assert p.returncode == 0, p.stderr
    lines = [ln.strip() for ln in p.stderr.splitlines() if "start-up:" in ln]
    for phase in ("checked", "instantiated", "initialized"):
        assert f"start-up: {phase} 40 of 40 components (100 %)" in lines, p.stderr
        assert any(ln.startswith(f"start-up: {phase} ") and "(100 %)" not in ln for ln in lines), p.stderr
    assert len(lines) <= 3 * 5, p.stderr          # the first report and one per 25 %, per phase
    q = _run(tmp_path, ssd, "--quiet")
    assert q.returncode == 0 and "start-up" not in q.stderr, q.stderr
    # a start-up quicker than the threshold says nothing
    r = _run(tmp_path, ssd, after="60")
    assert r.returncode == 0 and "start-up" not in r.stderr, r.stderr


def test_startup_progress_reports_after_the_delay_then_the_end_of_each_phase():
    calls = []
    sp = StartupProgress(lambda *a: calls.append(a), delay=0.0, every=1e9)
    for k in range(1, 11):
        sp.tick("instantiate", k, 10)
    sp.tick("initialize", 5, 10)          # within `every` of the last report: not reported
    assert calls == [("instantiate", 1, 10), ("instantiate", 10, 10)]
    quiet = StartupProgress(lambda *a: calls.append(a), delay=1e9)
    for k in range(1, 11):
        quiet.tick("instantiate", k, 10)
    assert len(calls) == 2


def test_initialization_passes_end_at_the_fixed_point(built_fmus, tmp_path, monkeypatch):
    # unconnected instances: one propagation pass finds nothing to propagate (before: as many
    # passes as instances, n^2 reads: 3000 instances spent about a minute there)
    from cosim.instance import Instance
    reads = [0]
    orig = Instance.read_outputs

    def counted(self, t=None):
        reads[0] += 1
        return orig(self, t)
    monkeypatch.setattr(Instance, "read_outputs", counted)
    n = 30
    r = simulate(load_system(str(_many(tmp_path, built_fmus / "SignalSourceNative.fmu", n))), stop=0.002, step=0.001)
    assert r.ok, r.message
    # one pass, the read after exitInitializationMode, two steps
    assert reads[0] == n * 4, reads[0]


def _stepping_order_by_definition(cs):
    names = [c.name for c in cs.spec.components]
    deps = {n: set() for n in names}
    for con in cs.spec.connections:
        if con.start_element != con.end_element:
            deps[con.end_element].add(con.start_element)
    feed = {n: any(cs.models[n].feedthrough.values()) for n in names}
    order, remaining = [], list(names)
    while remaining:
        ready = [n for n in remaining if deps[n] <= set(order)]
        if not ready:
            ready = [n for n in remaining if not feed[n]] or remaining[:1]
        order.append(ready[0])
        remaining.remove(ready[0])
    return order


def test_the_stepping_order_is_the_one_its_definition_gives():
    rng = random.Random(7)
    for _ in range(2000):
        n = rng.randint(1, 9)
        names = [f"c{i}" for i in rng.sample(range(20), n)]
        cons = [NS(start_element=rng.choice(names), end_element=rng.choice(names))
                for _ in range(rng.randint(0, 2 * n))]
        models = {x: NS(feedthrough={"y": frozenset(["u"]) if rng.random() < .5 else frozenset()}) for x in names}
        cs = NS(spec=NS(components=[NS(name=x) for x in names], connections=cons), models=models)
        assert stepping_order(cs) == _stepping_order_by_definition(cs), (names, cons)
