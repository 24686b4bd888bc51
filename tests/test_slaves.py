"""Slaves instantiated directly (no binary): adapters, feedthrough, state, errors."""
import pytest

from conftest import LEAVE_AFTER_OUTPUT, load_slave
from legsea_core import controller as ctl
from legsea_core import plant as pl
from legsea_core.params import ControllerParams, PlantParams

plant_mod = load_slave("src/plant_fmu/legsea_plant_slave.py")
ctrl_mod = load_slave("src/controller_fmu/legsea_mrac_slave.py")
ref_mod = load_slave("src/reference_fmu/legsea_gait_slave.py")


def make(cls):
    s = cls(instance_name="test", resources=".")
    vr = {v.name: v.value_reference for v in s.vars.values()}
    return s, vr


def get(s, vr, *names):
    return s.get_real([vr[n] for n in names])


def test_plant_slave_steps_the_core_model():
    s, vr = make(plant_mod.LegSeaPlant)
    s.setup_experiment(0.0, None, None)
    s.set_real([vr["D"], vr["phi0"]], [0.8, 0.25])
    s.exit_initialization_mode()
    assert get(s, vr, "phi")[0] == 0.25
    s.set_real([vr["U_eq"], vr["tau_D"]], [0.3, 0.01])
    assert s.do_step(0.0, 2.5e-3)
    c = PlantParams(D=0.8).derived()
    x = pl.advance(pl.initial_state(c, 0.25, 0, 0, 0), (0.3, 0.01), c, 0.0, 2.5e-3, 1e-3)
    assert get(s, vr, "phi", "phi_dot", "tau_sea", "tau_sea_dot", "delta", "L_sea", "F_sea") == \
        list(pl.outputs(x, c))


def test_plant_state_rollback_is_bit_for_bit():
    s, vr = make(plant_mod.LegSeaPlant)
    s.exit_initialization_mode()
    s.set_real([vr["U_eq"]], [0.5])
    s.do_step(0.0, 1e-3)
    snap = s._get_fmu_state()
    s.do_step(1e-3, 1e-3)
    first = get(s, vr, "phi", "phi_dot", "tau_sea", "tau_sea_dot")
    s.do_step(2e-3, 1e-3)
    s._set_fmu_state(s._fmu_state_from_bytes(s._fmu_state_to_bytes(snap)))
    s.do_step(1e-3, 1e-3)
    assert get(s, vr, "phi", "phi_dot", "tau_sea", "tau_sea_dot") == first


def test_controller_has_direct_feedthrough_and_matches_the_core():
    s, vr = make(ctrl_mod.MracBacksteppingController)
    s.exit_initialization_mode()
    names = ["r", "r_dot", "r_ddot", "x1", "x2", "z1", "z2"]
    u = [0.5, 0.1, 0.0, 0.2, 0.05, 0.3, 0.0]
    s.set_real([vr[n] for n in names], u)
    cc = ctl.constants(ControllerParams())
    st = ctl.latch(ctl.initial_state(cc.params), [0.0] * 7)
    assert get(s, vr, "U_eq")[0] == ctl.outputs(cc, st, u).U_eq      # no doStep needed
    u2 = list(u)
    u2[3] = 0.21
    s.set_real([vr["x1"]], [0.21])
    assert get(s, vr, "U_eq")[0] == ctl.outputs(cc, st, u2).U_eq
    assert s.do_step(0.0, 1e-3)
    st = ctl.step(cc, st, u2, 1e-3)
    assert get(s, vr, "Kx1", "Kr", "xm2") == [st[ctl.KX1], st[ctl.KR], st[ctl.XM2]]


def test_controller_state_rollback_includes_the_adaptive_gains():
    s, vr = make(ctrl_mod.MracBacksteppingController)
    s.set_string([vr["derivative_mode"]], ["filtered"])
    s.exit_initialization_mode()
    names = [vr[n] for n in ("r", "x1", "x2", "z1")]
    s.set_real(names, [0.5, 0.2, 0.1, 0.3])
    s.do_step(0.0, 1e-3)
    snap = s._get_fmu_state()
    s.set_real(names, [0.5, 0.21, 0.11, 0.31])
    s.do_step(1e-3, 1e-3)
    first = get(s, vr, "U_eq", "Kx1", "Kx2", "Kr", "Theta1", "Theta2", "xm1")
    s.set_real(names, [0.4, 0.0, 0.0, 0.0])
    s.do_step(2e-3, 1e-3)
    s._set_fmu_state(snap)
    s.set_real(names, [0.5, 0.21, 0.11, 0.31])
    s.do_step(1e-3, 1e-3)
    assert get(s, vr, "U_eq", "Kx1", "Kx2", "Kr", "Theta1", "Theta2", "xm1") == first


def test_a_bad_parameter_is_logged_and_refuses_to_step():
    s, vr = make(plant_mod.LegSeaPlant)
    s.set_real([vr["m"]], [-2.0])
    s.exit_initialization_mode()
    assert s.do_step(0.0, 1e-3) is False
    msgs = [m.msg for m in s.log_queue]
    assert any("`m` must be positive, got -2.0" in m for m in msgs)
    # as an error (the host's logger filters by status and category)
    from pythonfmu.enums import Fmi2Status
    bad = [m for m in s.log_queue if "`m` must be positive" in m.msg]
    assert bad and all(m.status == Fmi2Status.error and m.category == "logStatusError" for m in bad)


def test_singularity_stops_the_plant_with_a_message():
    s, vr = make(plant_mod.LegSeaPlant)
    s.set_real([vr["phi0"], vr["phi_dot0"]], [-0.5, -30.0])
    s.exit_initialization_mode()
    ok = all(s.do_step(k * 1e-3, 1e-3) for k in range(20))
    assert not ok
    assert any("left the SEA's working range (-0.5489, 2.5926) rad" in m.msg for m in s.log_queue)


def test_reference_slave_fourier_and_table(tmp_path):
    s, vr = make(ref_mod.GaitReference)
    s.set_real([vr["period"]], [2.0])
    s.exit_initialization_mode()
    s.do_step(0.0, 0.5)
    from legsea_core.params import ReferenceParams
    from legsea_core.reference import fourier
    assert get(s, vr, "r", "r_dot", "r_ddot") == list(fourier(ReferenceParams(period=2.0), 0.5))
    f = tmp_path / "gait.csv"
    f.write_text("t,angle\n0,0\n1,0.5\n2,0\n")
    s2, vr2 = make(ref_mod.GaitReference)
    s2.set_string([vr2["table_file"]], [str(f)])
    s2.set_real([vr2["scale"]], [2.0])
    s2.exit_initialization_mode()
    s2.do_step(0.0, 1.0)
    assert get(s2, vr2, "r")[0] == pytest.approx(1.0)


def test_reference_slave_refuses_a_run_longer_than_its_table(tmp_path):
    """extrapolation = error (default): refused when initialization ends, or at the step past the end."""
    f = tmp_path / "gait.csv"
    f.write_text("t,angle\n0,0\n1,0.5\n2,0\n")
    s, vr = make(ref_mod.GaitReference)
    s.set_string([vr["table_file"]], [str(f)])
    s.setup_experiment(0.0, 5.0, None)
    s.exit_initialization_mode()
    assert s.error and "t = 5.0 s is outside the reference table's time range [0.0, 2.0] s" in s.error
    assert s.do_step(0.0, 1.0) is False
    s2, vr2 = make(ref_mod.GaitReference)     # no stop time given: the step past the end fails
    s2.set_string([vr2["table_file"]], [str(f)])
    s2.exit_initialization_mode()
    assert s2.do_step(0.0, 1.0) is True and s2.do_step(1.0, 1.0) is True
    assert s2.do_step(2.0, 1.0) is False and "outside the reference table" in s2.error
    for mode, r3 in (("hold", 0.0), ("periodic", 0.5)):
        s3, vr3 = make(ref_mod.GaitReference)
        s3.set_string([vr3["table_file"], vr3["extrapolation"]], [str(f), mode])
        s3.setup_experiment(0.0, 5.0, None)
        s3.exit_initialization_mode()
        assert s3.error is None
        for k in range(3):
            assert s3.do_step(float(k), 1.0) is True
        assert get(s3, vr3, "r")[0] == pytest.approx(r3, abs=1e-12), mode   # r(3): held 0 / r(1) = 0.5


def test_model_description_declares_dependencies_and_units():
    s, vr = make(ctrl_mod.MracBacksteppingController)
    root = s.to_xml()
    names = [sv.get("name") for sv in root.find("ModelVariables")]
    outs = {names[int(u.get("index")) - 1]: u.get("dependencies")
            for u in root.find("ModelStructure/Outputs")}
    assert outs["Kx1"] == ""
    assert {names[int(i) - 1] for i in outs["U_eq"].split()} == {"r", "r_dot", "r_ddot", "x1", "x2", "z1", "z2", "r_dddot"}
    assert {names[int(i) - 1] for i in outs["e1"].split()} == {"x1"}
    units = {u.get("name") for u in root.find("UnitDefinitions")}
    assert {"rad", "N.m", "m/s2"} <= units


# ------------------------------------------------------------------------------ ComponentSlave

def _counting(monkeypatch, module, name="evaluate"):
    calls = [0]
    real = getattr(module, name)

    def counted(*a, **k):
        calls[0] += 1
        return real(*a, **k)
    monkeypatch.setattr(module, name, counted)
    return calls


def test_equations_run_once_per_step_as_in_process(monkeypatch):
    # Gauss-Seidel as the master does it: set inputs, step, read every output
    from legsea_core.closed_loop import simulate
    n = 50
    calls = _counting(monkeypatch, ctl)
    simulate(step=1e-3, stop=n * 1e-3)
    in_process = calls[0]
    s, vr = make(ctrl_mod.MracBacksteppingController)
    plant_calls = _counting(monkeypatch, pl, "outputs")
    p, pvr = make(plant_mod.LegSeaPlant)
    s.exit_initialization_mode()
    p.exit_initialization_mode()
    calls[0] = plant_calls[0] = 0
    outs = [vr[n_] for n_ in ctl.ControllerOutputs._fields]
    pouts = [pvr[n_] for n_ in pl.PlantOutputs._fields]
    u = s.get_real([vr["U_eq"]])[0]
    for k in range(n):
        p.set_real([pvr["U_eq"]], [u])
        assert p.do_step(k * 1e-3, 1e-3)
        y = p.get_real(pouts)
        s.set_real([vr[i] for i in ("r", "x1", "x2", "z1", "z2")], [0.1, y[0], y[1], y[2], y[3]])
        assert s.do_step(k * 1e-3, 1e-3)
        u = s.get_real(outs)[0]
    # the control law: the initial outputs, then per step once for the step and once for the outputs,
    # as in the in-process loop (it ran 3 times per step before ComponentSlave)
    assert calls[0] == in_process == 2 * n + 1
    assert plant_calls[0] == n               # the plant's outputs once per step


def test_an_input_that_does_not_change_does_not_recompute(monkeypatch):
    s, vr = make(ctrl_mod.MracBacksteppingController)
    s.exit_initialization_mode()
    calls = _counting(monkeypatch, ctl)
    s.set_real([vr["x1"]], [0.3])
    s.get_real([vr["U_eq"], vr["Kx1"]])
    s.set_real([vr["x1"]], [0.3])            # same value
    s.get_real([vr["U_eq"]])
    s.set_real([vr["x1"]], [0.31])           # changed: only feedthrough outputs are stale
    s.get_real([vr["Kx1"], vr["xm1"]])
    assert calls[0] == 1
    s.get_real([vr["U_eq"]])
    assert calls[0] == 2


def test_alpha_zero_is_a_value_and_nan_means_derived():
    import math
    s, vr = make(plant_mod.LegSeaPlant)
    assert math.isnan(get(s, vr, "alpha")[0])
    s.exit_initialization_mode()
    assert s.constants_[0].alpha == PlantParams().derived().alpha
    s2, vr2 = make(plant_mod.LegSeaPlant)
    s2.set_real([vr2["alpha"]], [0.0])
    s2.exit_initialization_mode()
    assert s2.constants_[0].alpha == 0.0
    root = s.to_xml()
    starts = {sv.get("name"): sv.find("Real").get("start") for sv in root.find("ModelVariables")
              if sv.find("Real") is not None}
    assert starts["alpha"] == "NaN" and starts["m"] == "2"


def _toy(outputs, step):
    from legsea_core.component import Component, Signal
    return Component(name="Toy", description="test", parameters=(), inputs=(Signal("u", "1", "in"),),
                     outputs=tuple(Signal(f"y{i}", "1", "out") for i in range(len(outputs))), feedthrough={},
                     constants=lambda: None, initial_state=lambda k, t0: [0.0],
                     evaluate=lambda k, s, u, h: (outputs, None), step=step)


def test_non_finite_outputs_are_checked_one_by_one():
    import math
    from legsea_fmi import ComponentSlave

    class Toy(ComponentSlave):
        component = _toy((math.inf, -math.inf), lambda k, s, u, t, h, aux: s)
    s = Toy(instance_name="toy")
    s.exit_initialization_mode()
    assert s.do_step(0.0, 0.1) is False      # math.fsum([inf, -inf]) would raise instead
    assert any("non-finite output y0=inf" in m.msg for m in s.log_queue)


def test_a_failing_step_is_logged_and_returns_false():
    from legsea_fmi import ComponentSlave

    def boom(k, s, u, t, h, aux):
        raise ZeroDivisionError("float division by zero")

    class Toy(ComponentSlave):
        component = _toy((1.0,), boom)
    s = Toy(instance_name="toy")
    s.exit_initialization_mode()
    assert s.do_step(0.0, 0.1) is False
    assert s.do_step(0.1, 0.1) is False      # stays failed, says why
    msgs = [m.msg for m in s.log_queue]
    assert any("step at t=0.0 failed: float division by zero" in m for m in msgs)
    assert any("cannot step at t=0.1" in m for m in msgs)


def test_slave_class_must_be_named_after_its_component():
    from legsea_fmi import ComponentSlave
    with pytest.raises(TypeError, match="must be named after its component"):
        class Other(ComponentSlave):
            component = _toy((1.0,), lambda k, s, u, t, h, aux: s)


def test_do_step_reuses_the_evaluation_its_outputs_were_served_from(monkeypatch):
    s, vr = make(ctrl_mod.MracBacksteppingController)
    s.exit_initialization_mode()
    s.set_real([vr["x1"]], [0.2])
    assert s.do_step(0.0, 1e-3)             # the sample interval is now 1e-3
    calls = _counting(monkeypatch, ctl)
    s.set_real([vr["x1"]], [0.25])
    u = s.get_real([vr["U_eq"]])[0]          # evaluated once ...
    assert s.do_step(1e-3, 1e-3)             # ... and reused by the step (same h)
    assert calls[0] == 2                     # + the outputs after the step
    # and it is the same numbers as the core's
    cc = ctl.constants(ControllerParams())
    st = ctl.latch(ctl.step(cc, ctl.latch(ctl.initial_state(cc.params), [0.0] * 7),
                            [0, 0, 0, 0.2, 0, 0, 0], 1e-3), [0, 0, 0, 0.2, 0, 0, 0])
    assert u == ctl.outputs(cc, st, [0, 0, 0, 0.25, 0, 0, 0]).U_eq


@pytest.mark.fmu
@pytest.mark.parametrize("name", ["LegSeaPlant", "MracBacksteppingController"])
def test_many_instances_of_one_fmu_in_one_process(built_fmus, name):
    # pythonfmu 0.7.0's binary takes one reference from the slave module's globals per
    # instance (legsea_fmi._pin_module_globals); without the fix the 2nd instance crashed
    import subprocess
    import sys
    code = (
        "import sys\n"
        "from fmpy import extract, read_model_description\n"
        "from fmpy.fmi2 import FMU2Slave\n"
        "path = sys.argv[1]\n"
        "md = read_model_description(path)\n"
        "d = extract(path)\n"
        "for k in range(6):\n"
        "    f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,\n"
        "                  instanceName=f'i{k}')\n"
        "    f.instantiate()\n"
        "    f.setupExperiment(startTime=0.0)\n"
        "    f.enterInitializationMode()\n"
        "    f.exitInitializationMode()\n"
        "    f.doStep(0.0, 1e-3)\n"
        "    f.terminate()\n"
        "    f.freeInstance()\n"
        "print('instances ok')\n" + LEAVE_AFTER_OUTPUT + "\n")
    r = subprocess.run([sys.executable, "-c", code, str(built_fmus / f"{name}.fmu")], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0 and "instances ok" in r.stdout, (r.returncode, r.stderr[-500:])


def test_the_lifecycle_hooks_run_at_their_points_of_the_fmi_calls():
    """A slave that is more than its declaration (NetworkBridge: a link) overrides the hooks,
    not the FMI methods: each hook runs at its point, and a step taken over by
    _step_component still passes the common checks first."""
    calls = []

    class LegSeaPlant(plant_mod.LegSeaPlant):
        def _on_output(self):
            calls.append(("output", self._initialized))

        def _on_initialized(self):
            calls.append(("initialized", self.constants_ is not None))

        def _step_component(self, t, h):
            calls.append(("step", t, h))
            return super()._step_component(t, h)

        def _on_terminate(self):
            calls.append(("terminate",))

    s, vr = make(LegSeaPlant)
    s.setup_experiment(0.0, None, None)
    get(s, vr, "phi")
    assert calls == [("output", False)]
    s.exit_initialization_mode()
    assert calls[-1] == ("initialized", True)
    assert s.do_step(0.0, 1e-3) and calls[-1] == ("step", 0.0, 1e-3)
    get(s, vr, "phi")
    assert calls[-1] == ("output", True)
    s.terminate()
    assert calls[-1] == ("terminate",)
    # a stopped instance does not reach the hook: the common checks refuse the step first
    s.set_real([vr["m"]], [-1.0])
    n = len(calls)
    assert not s.do_step(1e-3, 1e-3)
    assert ("step", 1e-3, 1e-3) not in calls[n:]
