"""Hardware in the loop without hardware: the NetworkBridge FMU against `cosim rig` (docs/hil.md).

Every rig is started here on 127.0.0.1 on a free port (--port 0, it prints the port) and
stopped here.
"""
import json
import re
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from cosim import load_system, simulate
from cosim.compare import Tolerance, compare_frames
from cosim.master import MemoryRecorder
from legsea_core.components import PLANT

from conftest import ensure_ended

pytestmark = pytest.mark.fmu
ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


class Rig:
    def __init__(self, built_fmus, tmp, *args):
        # its unzipped FMU goes into the test's temp folder (also when the test kills it)
        env = {**__import__("os").environ, "TMPDIR": str(tmp)}
        self.p = subprocess.Popen([sys.executable, "-m", "cosim", "rig", "--port", "0", "--fmu",
                                   str(built_fmus / "LegSeaPlant.fmu"), *args],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        line = self.p.stdout.readline()
        assert "serving LegSeaPlant on udp 127.0.0.1:" in line, line + self.p.stderr.read()
        self.port = int(re.search(r"127\.0\.0\.1:(\d+)", line).group(1))

    def kill(self):
        self.p.kill()
        self.p.wait(5)

    def stop(self):
        if self.p.stdout.closed:            # stopped already (by the test): what it printed
            return self.out
        if self.p.poll() is None:
            self.p.terminate()
            try:
                self.p.wait(5)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait(5)
        out = self.out = self.p.stdout.read()
        self.p.stdout.close()
        self.p.stderr.close()
        return out


@pytest.fixture
def rig(built_fmus, tmp_path):
    rigs = []

    def start(*args):
        tmp = tmp_path / f"rig{len(rigs)}"
        tmp.mkdir()
        r = Rig(built_fmus, tmp, *args)
        rigs.append(r)
        return r
    yield start
    for r in rigs:
        r.stop()


def _hil_ssd(tmp_path, built_fmus, port):
    text = (ROOT / "scenarios" / "walking_hil.ssd").read_text()
    text = text.replace('source="../fmus/', f'source="{built_fmus}/')
    assert 'name="port"><ssv:Integer value="50510"' in text          # the rig's default address
    text = text.replace('name="port"><ssv:Integer value="50510"', f'name="port"><ssv:Integer value="{int(port)}"')
    p = tmp_path / "hil.ssd"
    p.write_text(text)
    return p


def _open_loop_ssd(tmp_path, built_fmus, port, plant):
    """SignalSource -> U_eq of the plant or the bridge; nothing fed back."""
    comp = {"plant": "LegSeaPlant", "bridge": "NetworkBridge"}[plant]
    params = ('<ssv:Parameter name="phi0"><ssv:Real value="0.2"/></ssv:Parameter>' if plant == "plant" else
              f'<ssv:Parameter name="port"><ssv:Real value="{float(port)!r}"/></ssv:Parameter>'
              '<ssv:Parameter name="timeout"><ssv:Real value="0.5"/></ssv:Parameter>')
    outs = "".join(f'<ssd:Connector name="{s.name}" kind="output"><ssc:Real/></ssd:Connector>'
                   for s in PLANT.outputs)
    text = f'''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="open"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="open"><ssd:Elements>
    <ssd:Component name="u" type="application/x-fmu-sharedlibrary" source="{built_fmus}/SignalSource.fmu">
      <ssd:Connectors><ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors>
      <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" name="u">
        <ssv:Parameters><ssv:Parameter name="amplitude"><ssv:Real value="0.5"/></ssv:Parameter>
        <ssv:Parameter name="frequency"><ssv:Real value="3.0"/></ssv:Parameter></ssv:Parameters>
      </ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
    </ssd:Component>
    <ssd:Component name="plant" type="application/x-fmu-sharedlibrary" source="{built_fmus}/{comp}.fmu">
      <ssd:Connectors><ssd:Connector name="U_eq" kind="input"><ssc:Real/></ssd:Connector>
        <ssd:Connector name="tau_D" kind="input"><ssc:Real/></ssd:Connector>{outs}</ssd:Connectors>
      <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" name="plant">
        <ssv:Parameters>{params}</ssv:Parameters>
      </ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
    </ssd:Component>
  </ssd:Elements><ssd:Connections>
    <ssd:Connection startElement="u" startConnector="y" endElement="plant" endConnector="U_eq"/>
  </ssd:Connections></ssd:System>
</ssd:SystemStructureDescription>
'''
    p = tmp_path / f"open_{plant}.ssd"
    p.write_text(text)
    return p


def test_bridge_is_the_plant_one_step_late_exactly(built_fmus, rig, tmp_path):
    """Open loop, no losses (rig unpaced, a long timeout): the bridge's outputs at t_k+1 are
    the plant's at t_k, bit for bit."""
    r = rig("--no-pacing")
    hil = simulate(load_system(str(_open_loop_ssd(tmp_path, built_fmus, r.port, "bridge"))), stop=0.3,
                   step=1e-3, allow_unconnected=True).df
    sim = simulate(load_system(str(_open_loop_ssd(tmp_path, built_fmus, r.port, "plant"))), stop=0.3,
                   step=1e-3, allow_unconnected=True).df
    assert len(hil) == len(sim) == 301
    assert hil["plant.lost_packets"].iloc[-1] == 0 and hil["plant.late_packets"].iloc[-1] == 0
    for s in PLANT.outputs:
        c = f"plant.{s.name}"
        assert hil[c].iloc[0] == sim[c].iloc[0], c                # the welcome: outputs at the start
        np.testing.assert_array_equal(hil[c].to_numpy()[1:], sim[c].to_numpy()[:-1], err_msg=c)
    assert np.ptp(sim["plant.phi"]) > 1e-3                         # the plant did move


def _as_delayed(hil):
    """The HIL result with the bridge's plant signals named as walking_delayed.ssd's delay
    outputs (the measured plant), its counters left out: the columns walking_delayed has."""
    cols = {f"plant.{s.name}": f"delay.{s.name}" for s in PLANT.outputs}
    return hil.drop(columns=["plant.lost_packets", "plant.late_packets"]).rename(columns=cols)


def test_walking_hil_against_the_unpaced_rig_is_walking_delayed_bit_for_bit(built_fmus, rig, tmp_path,
                                                                             scenario_ssd):
    """No losses (rig unpaced, a long timeout): walking_hil.ssd is walking_delayed.ssd, every
    signal, bit for bit (the controller's, the reference's, the measured plant's)."""
    r = rig("--no-pacing")
    res = simulate(load_system(str(_hil_ssd(tmp_path, built_fmus, r.port))), stop=1.5,
                   overrides={"plant.timeout": 0.5})
    assert res.ok, res.message
    hil = res.df
    assert hil["plant.lost_packets"].iloc[-1] == 0 and hil["plant.late_packets"].iloc[-1] == 0
    sim = simulate(load_system(str(scenario_ssd("walking_delayed"))), stop=1.5).df
    hil = _as_delayed(hil)
    cols = [c for c in hil.columns if c != "time"]
    assert len(cols) == 25 and set(cols) <= set(sim.columns)   # with plant.U_v (the motor voltage)
    assert len(hil) == len(sim) == 1501
    for c in ["time"] + cols:
        np.testing.assert_array_equal(hil[c].to_numpy(), sim[c].to_numpy(), err_msg=c)
    assert np.ptp(sim["delay.phi"]) > 0.1                       # the leg did walk


def test_walking_hil_in_real_time_against_the_rig(built_fmus, rig, tmp_path, capsys, scenario_ssd):
    """walking_hil.ssd against the paced rig, the master paced (--realtime), 1 s, compared with
    its simulated counterpart walking_delayed.ssd (the plant's outputs one step late, docs/hil.md)
    inside the default tube of `cosim compare`, every signal. The reply timeout is 1 s (not
    walking_hil's 0.8 ms) so that a loaded machine delays the loop without losing replies;
    measured here: 0 lost, max |d phi| = 0 (the lossless loop is walking_delayed exactly).
    Asserted: the counters in the CSV and the sidecar, the pacing record, the tube."""
    r = rig()
    out = tmp_path / "hil.csv"
    p = subprocess.run([sys.executable, "-m", "cosim", "run", str(_hil_ssd(tmp_path, built_fmus, r.port)),
                        "--stop", "1", "--realtime", "--out", str(out), "--no-plots", "--transient", "0",
                        "--set", "plant.timeout=1.0"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    side = json.loads((tmp_path / "hil.json").read_text())
    hil = pd.read_csv(out)
    lost, late = int(hil["plant.lost_packets"].iloc[-1]), int(hil["plant.late_packets"].iloc[-1])
    assert side["metrics"]["plant.lost_packets"] == lost and side["metrics"]["plant.late_packets"] == late
    assert f"plant.lost_packets: {lost}" in p.stderr
    assert side["realtime"]["paced_steps"] == 1000
    ref = simulate(load_system(str(scenario_ssd("walking_delayed"))), stop=1.0).df
    test = _as_delayed(hil)
    d_phi = float(np.max(np.abs(test["delay.phi"].to_numpy() - ref["delay.phi"].to_numpy())))
    c = compare_frames(test, ref[[c for c in ref.columns if c in test.columns]], tolerance=Tolerance())
    rt = side["realtime"]
    with capsys.disabled():
        print(f"\n  walking_hil 1 s in real time vs walking_delayed: {lost} lost, {late} late replies; "
              f"lateness p99 {rt['p99_lateness_s'] * 1e3:.3f} ms; max |d phi| {d_phi:.3g} rad; "
              f"{len(c.signals) - len(c.failed)} of {len(c.signals)} signals inside the default tube")
    assert len(c.signals) == 25   # with plant.U_v (the motor voltage)
    assert c.passed, [(s.name, s.reason) for s in c.failed]


def test_dropped_replies_are_held_and_counted(built_fmus, rig, tmp_path):
    # a timeout long enough that only the dropped replies are lost, even on a loaded machine
    # (10 of them: 3 s of waiting)
    r = rig("--no-pacing", "--drop-every", "10")
    res = simulate(load_system(str(_hil_ssd(tmp_path, built_fmus, r.port))), stop=0.1, step=1e-3,
                   overrides={"plant.timeout": 0.3})
    assert res.ok, res.message
    df = res.df
    assert df["plant.lost_packets"].iloc[-1] == 10          # steps 10, 20, ..., 100
    assert df["plant.late_packets"].iloc[-1] == 0            # a dropped reply never comes
    # step 10 (row 10) got no reply: its outputs are those of row 9, held
    assert df["plant.phi"].iloc[10] == df["plant.phi"].iloc[9]
    assert df["plant.phi"].iloc[11] != df["plant.phi"].iloc[10]
    assert df["plant.lost_packets"].iloc[9] == 0 and df["plant.lost_packets"].iloc[10] == 1


def test_policy_fail_stops_at_the_first_lost_reply(built_fmus, rig, tmp_path):
    r = rig("--no-pacing", "--drop-every", "7")
    res = simulate(load_system(str(_hil_ssd(tmp_path, built_fmus, r.port))), stop=0.1, step=1e-3,
                   overrides={"plant.timeout": 0.5, "plant.policy": "fail"})
    assert res.status == "failed" and res.failed_in == "step"
    assert "no reply from 127.0.0.1" in res.message and "to step 7 (t=0.006)" in res.message
    assert len(res.rows) == 7                                 # t = 0 .. 0.006


def test_a_killed_rig_never_blocks_the_master_past_the_timeout(built_fmus, rig, tmp_path):
    r = rig("--no-pacing")
    timeout = 0.005

    class KillAt(MemoryRecorder):
        def __init__(self):
            super().__init__()
            keep = self.record

            def record(row):
                keep(row)
                if abs(row[0] - 0.02) < 1e-9:
                    r.kill()
            self.record = record
    t0 = time.perf_counter()
    res = simulate(load_system(str(_hil_ssd(tmp_path, built_fmus, r.port))), stop=0.1,
                   step=1e-3, recorder=KillAt(), overrides={"plant.timeout": timeout})
    wall = time.perf_counter() - t0
    assert res.ok, res.message
    df = res.df
    lost = int(df["plant.lost_packets"].iloc[-1])
    # killed after the row at t = 0.02 (step 20): every one of steps 21..100 is lost (a loaded
    # machine may lose one before, too)
    assert lost - int(df["plant.lost_packets"].iloc[20]) == 80
    assert (df["plant.phi"].iloc[21:] == df["plant.phi"].iloc[20]).all()   # held
    # each lost step waited about the timeout: 0.4 s in all; a master blocked on a dead rig
    # would never end (the margin is for a loaded machine, not a measurement)
    assert wall < lost * timeout + 30.0


def test_no_rig_fails_the_initialization_clearly(built_fmus, tmp_path):
    import socket
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()                                                 # a port where nobody listens
    p = subprocess.run([sys.executable, "-m", "cosim", "run",
                        str(_hil_ssd(tmp_path, built_fmus, port)), "--set", "plant.connect_timeout=0.3",
                        "--stop", "0.01",
                        "--out", str(tmp_path / "x.csv"), "--quiet"], capture_output=True, text=True)
    assert p.returncode == 2, p.stderr
    assert f"no welcome from the rig at 127.0.0.1:{port} within 0.3 s" in p.stderr
    assert "Traceback" not in p.stderr


def test_rig_refuses_unknown_signals(built_fmus, rig, tmp_path):
    r = rig("--no-pacing")
    res = simulate(load_system(str(_hil_ssd(tmp_path, built_fmus, r.port))), stop=0.01, step=1e-3,
                   overrides={"plant.outputs": "phi,phi_dot,tau_sea,tau_sea_dot,delta,L_sea,F_sea,U_v"})
    assert res.ok                                             # the declared names: welcome
    from legsea_tools.rig import link_module
    L = link_module()
    assert L.parse_hello(L.hello_text(["U_eq"], ["phi"])) == (["U_eq"], ["phi"])
    with pytest.raises(L.ProtocolError, match="shorter than the 28-byte header"):
        L.unpack(b"LSEA")
    kind, seq, t, h, v = L.unpack(L.pack(L.STEP, 5, 0.25, 1e-3, [1.5, -2.0]))
    assert (kind, seq, t, h, v) == (L.STEP, 5, 0.25, 1e-3, [1.5, -2.0])


def test_bridge_parameter_checks():
    from legsea_core.bridge import BridgeParams
    from legsea_core.errors import ParameterError
    with pytest.raises(ParameterError, match="`policy` must be one of hold, fail, got 'drop'"):
        BridgeParams(policy="drop")
    with pytest.raises(ParameterError, match="`port` must be a whole number in 1..65535"):
        BridgeParams(port=70000.0)
    with pytest.raises(ParameterError, match="`outputs` must list each of"):
        BridgeParams(outputs="phi,phi")
    with pytest.raises(ParameterError, match="`timeout` must be a positive number"):
        BridgeParams(timeout=0.0)


def test_rig_bad_arguments_are_usage_errors():
    p = subprocess.run([sys.executable, "-m", "cosim", "rig", "--drop-every", "-1"], capture_output=True, text=True)
    assert p.returncode == 2 and "--drop-every must be >= 0" in p.stderr and "Traceback" not in p.stderr


def test_the_rig_serves_the_plant_of_walking_ssd():
    """The rig's default parameters are the plant's bindings in walking.ssd (and nothing else
    than phi0 and the input tau_D is bound there)."""
    import xml.etree.ElementTree as ET
    from legsea_tools.rig import WALKING_PLANT
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    root = ET.parse(ROOT / "scenarios" / "walking.ssd").getroot()
    plant = [c for c in root.iter(f"{{{ns['ssd']}}}Component") if c.get("name") == "plant"][0]
    bound = {p.get("name"): float(p.find("ssv:Real", ns).get("value"))
             for p in plant.iter(f"{{{ns['ssv']}}}Parameter")}
    assert {k: v for k, v in bound.items() if k != "tau_D"} == WALKING_PLANT


def test_a_rig_behind_the_master_gives_late_replies(built_fmus, rig, tmp_path):
    """The rig steps in real time (5 ms steps: 5 ms each), the master does not (unpaced) and
    waits 0.5 ms per step: the rig falls behind, its replies miss their steps (lost) and
    arrive later (late)."""
    r = rig()
    res = simulate(load_system(str(_hil_ssd(tmp_path, built_fmus, r.port))), stop=0.2, step=5e-3,
                   overrides={"plant.timeout": 5e-4})
    assert res.ok, res.message
    df = res.df
    lost, late = int(df["plant.lost_packets"].iloc[-1]), int(df["plant.late_packets"].iloc[-1])
    assert lost >= 10 and 1 <= late <= lost        # a late reply is one whose step was lost first
    assert (np.diff(df["plant.late_packets"].to_numpy()) >= 0).all()


# ----------------------------------------------------------------------------- lost replies

def _cosim(*args, env=None, **kw):
    return [sys.executable, "-m", "cosim", *map(str, args)]


def test_a_rig_killed_mid_run_fails_the_run_with_the_count(built_fmus, rig, tmp_path):
    """Before: 2455 of 4000 replies lost, "status": "ok", exit 0. Now beyond --max-lost (2 %):
    exit 1 with the count, the rows kept, the sidecar "failed"."""
    r = rig("--no-pacing")
    out = tmp_path / "hil.csv"
    p = subprocess.Popen(_cosim("run", _hil_ssd(tmp_path, built_fmus, r.port), "--stop", "3",
                                "--set", "plant.timeout=0.002", "--out", out, "--no-plots"),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = p.stderr.readline()
    while line and not line.startswith("  t = "):
        line = p.stderr.readline()
    assert line.startswith("  t = "), "no progress line"
    r.kill()                                              # the rig dies mid-run
    _, err = p.communicate(timeout=120)
    assert p.returncode == 1, err
    df = pd.read_csv(out)
    lost = int(df["plant.lost_packets"].iloc[-1])
    assert len(df) == 3001 and 0 < lost < 3000
    errors = [ln for ln in err.splitlines() if "error" in ln]
    assert errors == [f"cosim run: error: {lost} of 3000 replies of the rig lost ({100 * lost / 3000:.3g} %; "
                      "plant: each a step that kept the last sample), more than --max-lost 2 %; the rows are written"]
    side = json.loads((tmp_path / "hil.json").read_text())
    assert side["status"] == "failed" and f"{lost} of 3000 replies" in side["message"]
    assert "Traceback" not in err


def test_any_lost_reply_is_one_warning_line_even_with_quiet(built_fmus, rig, tmp_path):
    r = rig("--no-pacing", "--drop-every", "100")
    ssd = _hil_ssd(tmp_path, built_fmus, r.port)
    run = lambda *a: subprocess.run(_cosim("run", ssd, "--stop", "0.2", "--set", "plant.timeout=0.3", "--quiet",
                                           *a), capture_output=True, text=True, timeout=120)
    p = run("--out", tmp_path / "a.csv")                  # 2 of 200 lost: 1 %, under the default 2 %
    assert p.returncode == 0, p.stderr
    assert p.stderr.splitlines() == ["cosim: warning: 2 of 200 replies of the rig lost (1 %; plant: each a step "
                                     "that kept the last sample)"]
    assert json.loads((tmp_path / "a.json").read_text())["status"] == "ok"
    p = run("--out", tmp_path / "b.csv", "--max-lost", "0.5")
    assert p.returncode == 1
    assert p.stderr.splitlines() == ["cosim run: error: 2 of 200 replies of the rig lost (1 %; plant: each a step "
                                     "that kept the last sample), more than --max-lost 0.5 %; the rows are written"]
    assert json.loads((tmp_path / "b.json").read_text())["status"] == "failed"
    assert len(pd.read_csv(tmp_path / "b.csv")) == 201


def test_max_lost_must_be_a_percentage(scenario_ssd, tmp_path):
    p = subprocess.run(_cosim("run", scenario_ssd("walking"), "--max-lost", "200", "--out", tmp_path / "x.csv"),
                       capture_output=True, text=True)
    assert p.returncode == 2 and "--max-lost must be a percentage in 0..100, got 200.0" in p.stderr
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize("case", ["unknown-variable", "port-in-use", "value-refused"])
def test_rig_error_paths_leave_no_temporary_folder(built_fmus, tmp_path, case):
    import os
    import socket
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    try:
        args = {"unknown-variable": ["--set", "nosuch=1"], "port-in-use": ["--port", busy.getsockname()[1]],
                # before: served, then an internal error (exit 3) at a bridge's first step
                "value-refused": ["--set", "m=-1", "--port", "0"]}[case]
        p = subprocess.run(_cosim("rig", "--fmu", built_fmus / "LegSeaPlant.fmu", *args), capture_output=True,
                           text=True, env={**os.environ, "TMPDIR": str(tmp)}, timeout=60)
    finally:
        busy.close()
    assert p.returncode == 2, p.stderr
    assert {"unknown-variable": "has no variable(s) nosuch", "port-in-use": "cannot listen on udp",
            "value-refused": "cosim rig: error: the rig's LegSeaPlant refuses its values: rig: `m` must be "
                             "positive, got -1.0"}[case] in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr
    assert os.listdir(tmp) == []


def test_a_plant_that_fails_on_the_rig_ends_that_run_not_the_rig(built_fmus, rig, tmp_path):
    """Before: the rig ended with an internal error (exit 3) at the plant's failing step. Now it
    says why in one line and serves the next HELLO; the bridge's run fails with the lost count."""
    r = rig("--no-pacing", "--set", "D=1e308")          # accepted at start-up, fails at the first step
    ssd = _hil_ssd(tmp_path, built_fmus, r.port)
    for name in ("a", "b"):                              # the second run: the rig still answers HELLO
        p = subprocess.run(_cosim("run", ssd, "--stop", "0.005", "--set", "plant.timeout=0.3", "--quiet",
                                  "--out", tmp_path / f"{name}.csv"), capture_output=True, text=True, timeout=120)
        assert p.returncode == 1, p.stderr
        # the first reply comes (sent before the failing step), the next four do not
        assert "4 of 5 replies of the rig lost" in p.stderr and "Traceback" not in p.stderr
    assert r.p.poll() is None, "the rig ended"
    out = r.stop()
    failed = [ln for ln in out.splitlines() if "the plant failed at t=0.0" in ln]
    assert len(failed) == 2 and "D = 1e+308" in failed[0], out


def test_sighup_stops_the_rig_and_leaves_no_temporary_folder(built_fmus, tmp_path):
    """Before: SIGHUP (the terminal closed) killed the rig (exit 129) and left its cosim_rig_* folder."""
    import os
    import signal
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    p = subprocess.Popen(_cosim("rig", "--fmu", built_fmus / "LegSeaPlant.fmu", "--port", "0"), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env={**os.environ, "TMPDIR": str(tmp)})
    try:
        assert "serving LegSeaPlant" in p.stdout.readline()
        p.send_signal(signal.SIGHUP)
        out, err = p.communicate(timeout=30)
    finally:
        ensure_ended(p)
    assert p.returncode == 0, err
    assert "cosim rig: stopped after 0 steps" in out
    assert os.listdir(tmp) == []


def test_a_second_bridge_is_refused_while_the_rig_serves_one(built_fmus, rig, tmp_path):
    """Before: the second HELLO took the plant from the first run, which went on with held samples
    (62 % of its replies lost) and a count as its only sign."""
    import signal
    r = rig("--no-pacing")
    ssd = _hil_ssd(tmp_path, built_fmus, r.port)
    first = subprocess.Popen(_cosim("run", ssd, "--stop", "60", "--set", "plant.timeout=0.3", "--no-plots",
                                    "--out", tmp_path / "first.csv"),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = first.stderr.readline()
        while line and not line.startswith("  t = "):
            line = first.stderr.readline()
        assert line.startswith("  t = "), "no progress line"
        second = subprocess.run(_cosim("run", ssd, "--stop", "0.1", "--quiet", "--out", tmp_path / "second.csv"),
                                capture_output=True, text=True, timeout=60)
        assert second.returncode == 2, second.stderr
        assert ("refused the bridge: the rig is serving another bridge (127.0.0.1:") in second.stderr
        assert "start another rig (--port) for a second run" in second.stderr
        first.send_signal(signal.SIGTERM)
        _, err = first.communicate(timeout=60)
    finally:
        ensure_ended(first)
    assert first.returncode == 130, err
    df = pd.read_csv(tmp_path / "first.csv")
    assert len(df) > 1 and df["plant.lost_packets"].iloc[-1] == 0
