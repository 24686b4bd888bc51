import importlib.util
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# Shared data that is not in the checkout: the FMI Reference FMUs (FMUs nobody on this project
# wrote). One place says where they are: $COSIM_REFERENCE_FMUS, else ../shared/reference-fmus
# beside the checkout (where CI puts them).
REFERENCE_FMUS = Path(os.environ.get("COSIM_REFERENCE_FMUS")
                      or ROOT.parent / "shared" / "reference-fmus").resolve()

# CI sets CI=true (or CI=1): there, missing shared data is a failure, not a silent skip.
IN_CI = os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")

# Tests that use one of these fixtures build or run real FMUs: they get the `fmu` marker
# automatically (pytest_collection_modifyitems below), so `-m "not fmu"` builds nothing.
# The project's FMUs, the shipped systems pointed at them, the Reference FMUs, and the test
# modules' own FMUs (test_fmi3.gain3: a pythonfmu3 FMU; test_sweep.probe_ssd: a pythonfmu one).
FMU_FIXTURES = frozenset({"built_fmus", "walking_ssd", "scenario_ssd", "reference_fmus",
                          "gain3", "probe_ssd"})


def missing_shared_data(what: str):
    """Skip a test whose shared data is absent, or fail it under CI (where it must be there)."""
    message = f"{what} (set COSIM_REFERENCE_FMUS or put ../shared beside the checkout)"
    if IN_CI:
        pytest.fail(f"CI: {message}", pytrace=False)
    pytest.skip(message)


def pytest_collection_modifyitems(config, items):
    """Mark every test that (directly or through another fixture) uses a built-FMU fixture."""
    for item in items:
        if FMU_FIXTURES.intersection(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.fmu)


@pytest.fixture(scope="session")
def reference_fmus():
    """The FMI Reference FMUs' folder (``fmi2/``, ``fmi3/``, ``<Model>_out.csv``)."""
    if not (REFERENCE_FMUS / "fmi2").is_dir() or not (REFERENCE_FMUS / "fmi3").is_dir():
        missing_shared_data(f"no FMI Reference FMUs at {REFERENCE_FMUS}")
    return REFERENCE_FMUS


def load_slave(rel: str):
    """Import a slave script by path (pythonfmu's own tests instantiate slaves directly)."""
    path = ROOT / rel
    name = path.stem
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="session", autouse=True)
def _temporary_files_in_pytests_folder(tmp_path_factory):
    """Every temporary file of the session (fmpy's unzipped FMUs, Dask's scratch space, the
    child processes' files) goes below pytest's own base folder, which pytest rotates (it
    keeps the last three runs), so the suite leaves nothing of its own in the temp folder."""
    import os
    import tempfile
    folder = tmp_path_factory.getbasetemp() / "tmp"
    folder.mkdir(exist_ok=True)
    old_env, old_dir = os.environ.get("TMPDIR"), tempfile.tempdir
    os.environ["TMPDIR"] = str(folder)
    tempfile.tempdir = str(folder)
    yield folder
    tempfile.tempdir = old_dir
    if old_env is None:
        os.environ.pop("TMPDIR", None)
    else:
        os.environ["TMPDIR"] = old_env


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory):
    """Every FMU of the project built from the sources into a temporary folder (once per session)."""
    from legsea_tools.build import build
    dest = tmp_path_factory.mktemp("fmus")
    build(dest=dest, force=True, log=lambda m: None)
    return dest


@pytest.fixture(scope="session")
def walking_ssd(built_fmus, tmp_path_factory):
    """walking.ssd with its FMU sources pointed at the freshly built FMUs."""
    text = (ROOT / "scenarios" / "walking.ssd").read_text()
    text = text.replace('source="../fmus/', f'source="{built_fmus}/')
    p = tmp_path_factory.mktemp("ssd") / "walking.ssd"
    p.write_text(text)
    return p


@pytest.fixture(scope="session")
def scenario_ssd(built_fmus, tmp_path_factory):
    """A shipped scenario (walking, walking_pid, walking_native) pointed at the built FMUs."""
    folder = tmp_path_factory.mktemp("scenarios")

    def make(name):
        text = (ROOT / "scenarios" / f"{name}.ssd").read_text()
        p = folder / f"{name}.ssd"
        p.write_text(text.replace('source="../fmus/', f'source="{built_fmus}/'))
        return p
    return make


def ensure_ended(*procs) -> None:
    """Kill and reap each subprocess a test started that is still running (its ``finally``:
    nothing the test started outlives it)."""
    for p in procs:
        if p.poll() is None:
            p.kill()
            p.wait()


def native_plant(built_fmus, folder):
    """The C plant's binary from the built LegSeaPlantNative.fmu (unpacked into ``folder``), with
    the argument types of its test hooks: legsea_plant_rhs, legsea_plant_outputs,
    legsea_plant_kernel and legsea_plant_voltage."""
    import ctypes
    import zipfile
    with zipfile.ZipFile(built_fmus / "LegSeaPlantNative.fmu") as zf:
        zf.extractall(folder)
    lib = ctypes.CDLL(str(folder / "binaries" / "linux64" / "LegSeaPlantNative.so"))
    dp = ctypes.POINTER(ctypes.c_double)
    lib.legsea_plant_rhs.argtypes = [dp, dp, dp, dp]
    lib.legsea_plant_outputs.argtypes = [dp, dp, dp]
    lib.legsea_plant_kernel.argtypes = [dp, ctypes.c_double, dp]
    lib.legsea_plant_voltage.argtypes = [dp, dp, ctypes.c_double, dp]
    return lib


def native_mrac(built_fmus, folder):
    """The C controller's test hook through the built MracBacksteppingControllerNative binary
    (unpacked into ``folder``): ``evaluate(p, modes, s, u, h)`` gives legsea_mrac_evaluate's 20
    numbers (the outputs, the state derivatives, x2dot) for the ControllerParams ``p``, its four
    String parameters ``modes`` (bytes), the state ``s`` and the inputs ``u``; a refusal fails."""
    import ctypes
    import math
    import zipfile
    from legsea_core.component import values_of
    from legsea_core.components import MRAC
    with zipfile.ZipFile(built_fmus / "MracBacksteppingControllerNative.fmu") as zf:
        zf.extractall(folder)
    lib = ctypes.CDLL(str(folder / "binaries" / "linux64" / "MracBacksteppingControllerNative.so"))
    DP = ctypes.POINTER(ctypes.c_double)
    lib.legsea_mrac_evaluate.argtypes = [DP, ctypes.POINTER(ctypes.c_char_p), DP, DP, ctypes.c_double, DP,
                                         ctypes.c_char_p, ctypes.c_size_t]

    def arr(v):
        return (ctypes.c_double * len(v))(*v)

    def evaluate(p, modes, s, u, h):
        vals = values_of((p,), MRAC.variables())
        vars_ = [0.0 if v.kind == "String" else (math.nan if vals[v.path] is None else float(vals[v.path]))
                 for v in MRAC.variables()] + [0.0] * (len(MRAC.inputs) + len(MRAC.outputs))
        out, err = (ctypes.c_double * 20)(), ctypes.create_string_buffer(512)
        rc = lib.legsea_mrac_evaluate(arr(vars_), (ctypes.c_char_p * 4)(*modes), arr(s), arr(u), h, out, err, 512)
        assert rc == 0, err.value
        return list(out)
    return evaluate


def fmu_rollback(path: str, instance: str = "rollback"):
    """Through the binary: step, save (and serialize) the state, step on, restore, step again.

    Returns (outputs after the first step from the saved state, the same after restoring the
    saved state, the same after restoring the deserialized state); a correct FMU gives three
    identical lists.
    """
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance)
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    outs = [vr[n] for n in ("phi", "phi_dot", "tau_sea", "tau_sea_dot")]
    f.setReal([vr["U_eq"]], [0.4])
    f.doStep(0.0, 1e-3)
    state = f.getFMUstate()
    blob = f.serializeFMUstate(state)
    f.doStep(1e-3, 1e-3)
    first = f.getReal(outs)
    f.setReal([vr["U_eq"]], [-3.0])
    f.doStep(2e-3, 1e-3)
    f.setFMUstate(state)
    f.setReal([vr["U_eq"]], [0.4])
    f.doStep(1e-3, 1e-3)
    restored = f.getReal(outs)
    f.doStep(2e-3, 1e-3)
    f.setFMUstate(f.deSerializeFMUstate(blob))
    f.setReal([vr["U_eq"]], [0.4])
    f.doStep(1e-3, 1e-3)
    deserialized = f.getReal(outs)
    f.freeFMUstate(state)
    f.terminate()
    f.freeInstance()
    return first, restored, deserialized


def fmi3_plant_rollback(path: str, instance: str):
    """Through an FMI 3 plant's binary: step, save (and serialize) the state, step on, step with
    another input, restore, step again. Returns (outputs from the saved state, after the other
    input, after restoring, after deserializing, the time read after the first two steps)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f = FMU3Slave(guid=md.guid, unzipDirectory=extract(path),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance)
    f.instantiate()
    try:
        f.enterInitializationMode(startTime=0.0)
        f.exitInitializationMode()
        outs = [vr[n] for n in ("phi", "phi_dot", "tau_sea", "tau_sea_dot")]
        f.setFloat64([vr["U_eq"]], [0.4])
        f.doStep(0.0, 1e-3)
        state = f.getFMUState()
        blob = f.serializeFMUState(state)
        f.doStep(1e-3, 1e-3)
        first = f.getFloat64(outs)
        time = f.getFloat64([vr["time"]])[0]
        f.setFloat64([vr["U_eq"]], [-3.0])
        f.doStep(2e-3, 1e-3)
        moved = f.getFloat64(outs)
        f.setFMUState(state)
        f.setFloat64([vr["U_eq"]], [0.4])
        f.doStep(1e-3, 1e-3)
        restored = f.getFloat64(outs)
        f.doStep(2e-3, 1e-3)
        f.setFMUState(f.deserializeFMUState(blob))
        f.setFloat64([vr["U_eq"]], [0.4])
        f.doStep(1e-3, 1e-3)
        deserialized = f.getFloat64(outs)
        f.freeFMUState(state)
        f.terminate()
    finally:
        f.freeInstance()
    return first, moved, restored, deserialized, time


def fmpy_like_the_c_host(fmu, inputs, step, stop, sets):
    """fmpy driving an FMU with the same calls as cosim/chost/fmi2host.c or fmi3host.c (by the
    FMU's FMI version): inputs held from the last row of ``inputs`` at or before each
    communication point, ``sets`` applied in initialization mode, every Real/Float64 scalar
    output recorded at each point."""
    import numpy as np
    import pandas as pd
    from fmpy import extract, read_model_description
    md = read_model_description(str(fmu))
    fmi3 = md.fmiVersion.startswith("3")
    var = {v.name: v for v in md.modelVariables}
    outs = [v for v in md.modelVariables if v.causality == "output"
            and (v.type == "Float64" and not v.dimensions if fmi3 else v.type == "Real")]
    ins = [c for c in inputs.columns if c != "time"]
    if fmi3:
        from fmpy.fmi3 import FMU3Slave as Slave
    else:
        from fmpy.fmi2 import FMU2Slave as Slave
    f = Slave(guid=md.guid, unzipDirectory=extract(str(fmu)),
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="fmpy")
    f.instantiate()
    if fmi3:
        f.enterInitializationMode(startTime=0.0, stopTime=stop)
        get, set_ = f.getFloat64, f.setFloat64
    else:
        f.setupExperiment(startTime=0.0, stopTime=stop)
        f.enterInitializationMode()
        get, set_ = f.getReal, f.setReal
    for k, v in sets.items():
        set_([var[k].valueReference], [v])
    rows, times = [], inputs["time"].to_numpy()
    n = int(round(stop / step))
    for k in range(n + 1):
        t = k * step
        i = int(np.searchsorted(times, t + 1e-9 * step, side="right")) - 1
        if ins:
            set_([var[c].valueReference for c in ins], list(inputs[ins].to_numpy()[max(i, 0)]))
        if k == 0:
            f.exitInitializationMode()
        rows.append([t] + get([v.valueReference for v in outs]))
        if k == n:
            break
        f.doStep(t, step)
    f.terminate()
    f.freeInstance()
    return pd.DataFrame(rows, columns=["time"] + [v.name for v in outs])


# The end of a test's own plain-fmpy child process (no cosim: nothing releases pythonfmu at exit).
# pythonfmu 0.7.0's exit-time read of freed memory (below; docs/reliability.md, "pythonfmu 0.7.0 at
# process exit") aborts such a process once in a while after its work is done and printed; it
# leaves, as the documented workaround does, with os._exit once its output is flushed. What the
# test asserts is printed before.
LEAVE_AFTER_OUTPUT = "import os as _os, sys as _sys; _sys.stdout.flush(); _sys.stderr.flush(); _os._exit(0)"


# pythonfmu 0.7.0's binary reads freed memory while the process that loaded it exits
# (docs/reliability.md, "pythonfmu 0.7.0 at process exit"): glibc then aborts the process
# ("corrupted double-linked list", exit 134) after every test passed, once in a while. The
# command line leaves with os._exit once its results are written; the test session does the
# same, after pytest has reported and with pytest's own exit status.
def pytest_sessionfinish(session, exitstatus):
    session.config._cosim_exitstatus = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    status = getattr(config, "_cosim_exitstatus", None)
    if status is None or "cosim.instance" not in sys.modules:
        return
    if not sys.modules["cosim.instance"].PYTHONFMU_LOADED:
        return
    import os
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    finally:
        os._exit(status)
