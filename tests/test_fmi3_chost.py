"""The FMI 3.0 builds of our Python FMUs in a C host.

`cosim/chost/fmi3host.c` (the FMI 3.0 twin of fmi2host.c) runs every FMI 3 Python FMU with an
empty environment (no LD_PRELOAD, no PYTHONHOME, no PYTHONPATH, not even PATH): their
`binaries/x86_64-linux/<id>.so` is the self-loading shim (src/pyshim/legsea_pyshim3.c), which
loads libpython itself. The host's 17-digit CSV equals, bit for bit, fmpy's run of the same FMU
with the same calls. Also: the FMI 3 C plant in the same host (a check of the host), the shim's
error path, a plain pythonfmu3 FMU (the shim taken out) with and without doctor's environment,
the shim inside fmpy loading nothing, and `cosim doctor` naming the mode."""
import os
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from conftest import LEAVE_AFTER_OUTPUT, fmpy_like_the_c_host

from cosim.compare import read_result
from legsea_tools.build import SLAVES3
from test_interop import _doctor_env, _inputs

pytest.importorskip("pythonfmu3")
pytestmark = pytest.mark.fmu
STEP, STOP = 0.001, 0.5


@pytest.fixture(scope="module")
def chost3(tmp_path_factory):
    from cosim.chost import c_compiler, compile_host
    if not c_compiler():
        pytest.skip("no C compiler")
    return compile_host(str(tmp_path_factory.mktemp("chost3")), fmi=3)


def _fmu3(built_fmus, name):
    return built_fmus / "fmi3" / f"{name}.fmu"


_fmpy3_like_the_host = fmpy_like_the_c_host      # conftest: the same calls as the C host


def _unzipped(fmu, folder):
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    return folder


def _run_in_fmi3host(fmu, inputs_of, chost3, tmp_path, env, sets=None):
    """Run ``fmu`` in fmi3host and in fmpy on the inputs of ``inputs_of``; both frames."""
    folder = _unzipped(fmu, tmp_path / fmu.stem)
    in_csv, inputs = _inputs(inputs_of, tmp_path)
    out_csv = tmp_path / f"{fmu.stem}_out.csv"
    sets = sets if sets is not None else ({"phi0": 0.25} if inputs_of == "LegSeaPlant" else {})
    cmd = [str(chost3), str(folder), str(in_csv), str(out_csv), "--step", str(STEP), "--stop", str(STOP)]
    for k, v in sets.items():
        cmd += ["--set", f"{k}={v!r}"]
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    assert p.returncode == 0, p.stderr
    return read_result(str(out_csv)), _fmpy3_like_the_host(fmu, inputs, STEP, STOP, sets), p


def _bit_for_bit(host, ref, what):
    assert list(host.columns) == list(ref.columns), what
    assert len(host) == len(ref) == int(round(STOP / STEP)) + 1
    for c in ref.columns:       # 17 significant digits: the same doubles
        np.testing.assert_array_equal(host[c].to_numpy(), ref[c].to_numpy(), err_msg=f"{what}.{c}")
    assert float(np.max(np.abs(host.drop(columns="time").to_numpy()))) > 0   # not an all-zero run


@pytest.mark.parametrize("name", sorted(SLAVES3))
def test_fmi3host_runs_each_fmi3_python_fmu_like_fmpy_with_an_empty_environment(name, built_fmus, chost3, tmp_path):
    fmu = _fmu3(built_fmus, name)
    assert _doctor_env(fmu) == {}                 # doctor: a non-Python host needs nothing
    # the PID controller takes the MRAC controller's loop signals (the same input names)
    inputs_of = "MracBacksteppingController" if name == "PidController" else name
    # the signal source is zero with its defaults: a sine on a step, set from the command line
    sets = {"amplitude": 0.3, "frequency": 2.0, "step_height": 0.1, "step_time": 0.2} \
        if name == "SignalSource" else None
    host, ref, _ = _run_in_fmi3host(fmu, inputs_of, chost3, tmp_path, env={}, sets=sets)
    _bit_for_bit(host, ref, name)


def test_fmi3host_runs_the_fmi3_c_plant_like_fmpy(built_fmus, chost3, tmp_path):
    """A check of the host itself on an FMU that needs no Python."""
    host, ref, _ = _run_in_fmi3host(_fmu3(built_fmus, "LegSeaPlantNative"), "LegSeaPlant", chost3, tmp_path, env={})
    _bit_for_bit(host, ref, "LegSeaPlantNative")
    assert host["phi"].iloc[0] == 0.25            # --set reached the FMU


def test_the_fmi3_python_plant_and_the_c_plant_agree_in_fmi3host(built_fmus, chost3, tmp_path):
    py, _, _ = _run_in_fmi3host(_fmu3(built_fmus, "LegSeaPlant"), "LegSeaPlant", chost3, tmp_path, env={})
    c, _, _ = _run_in_fmi3host(_fmu3(built_fmus, "LegSeaPlantNative"), "LegSeaPlant", chost3, tmp_path, env={})
    assert list(c.columns) == list(py.columns)
    for col in py.columns:
        np.testing.assert_allclose(c[col].to_numpy(), py[col].to_numpy(), rtol=1e-12, atol=1e-12, err_msg=col)


def test_the_fmi3_builds_carry_the_shim_as_the_fmi2_builds_do(built_fmus):
    for name in sorted(SLAVES3):
        with zipfile.ZipFile(_fmu3(built_fmus, name)) as zf:
            names = set(zf.namelist())
            record = zf.read("resources/legsea_pyshim.txt").decode()
        assert {f"binaries/x86_64-linux/{name}.so", f"binaries/x86_64-linux/{name}_pythonfmu.so",
                "resources/legsea_pyshim.txt", "sources/legsea_pyshim3.c",
                "sources/legsea_pyshim_core.h"} <= names, name
        assert not any(n.startswith("binaries/linux64/") for n in names)
        assert record.startswith("libpython=") and "\nhome=" in record


def _plain3(built_fmus, tmp_path, name="LegSeaPlant"):
    """fmi3/<name>.fmu as pythonfmu3 made it: its original binary back in place, no shim."""
    dst = tmp_path / "plain3" / f"{name}.fmu"
    dst.parent.mkdir()
    binary = f"binaries/x86_64-linux/{name}.so"
    with zipfile.ZipFile(_fmu3(built_fmus, name)) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            if item.filename in (binary, "resources/legsea_pyshim.txt", "sources/legsea_pyshim3.c",
                                 "sources/legsea_pyshim_core.h", "sources/legsea_pyshim_slaves.h"):
                continue
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":     # only the shim answers the derivatives
                data = data.replace(b' providesDirectionalDerivatives="true"', b"")
            if item.filename == f"binaries/x86_64-linux/{name}_pythonfmu.so":
                item.filename = binary
            zout.writestr(item, data)
    return dst


def test_a_plain_pythonfmu3_fmu_needs_the_doctors_environment_in_fmi3host(built_fmus, chost3, tmp_path):
    plain = _plain3(built_fmus, tmp_path)
    p = subprocess.run([sys.executable, "-m", "cosim", "doctor", str(plain)], capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "mode: needs LD_PRELOAD" in p.stdout and "export LD_PRELOAD=" in p.stdout
    env = _doctor_env(plain)
    assert set(env) == {"PYTHONHOME", "LD_PRELOAD"}
    # without it: the loader cannot resolve the Python C API
    folder = _unzipped(plain, tmp_path / "plain_dir")
    in_csv, _ = _inputs("LegSeaPlant", tmp_path)
    p = subprocess.run([str(chost3), str(folder), str(in_csv), str(tmp_path / "o.csv"), "--step", "0.001",
                        "--stop", "0.01"], capture_output=True, text=True, env={})
    assert p.returncode == 2 and "undefined symbol" in p.stderr, p.stderr
    # with exactly what doctor printed, nothing inherited: the same results as fmpy
    host, ref, _ = _run_in_fmi3host(plain, "LegSeaPlant", chost3, tmp_path, env={"PATH": "/usr/bin:/bin", **env})
    _bit_for_bit(host, ref, "plain LegSeaPlant")


def test_doctor_names_the_self_loading_mode_of_an_fmi3_fmu(built_fmus):
    for name in sorted(SLAVES3):
        p = subprocess.run([sys.executable, "-m", "cosim", "doctor", str(_fmu3(built_fmus, name))],
                           capture_output=True, text=True)
        assert p.returncode == 0, p.stdout + p.stderr
        assert "FMI 3.0 co-simulation" in p.stdout
        assert f"mode: self-loading (binaries/x86_64-linux/{name}.so is a shim" in p.stdout, p.stdout
        assert "export LD_PRELOAD=" not in p.stdout


def test_fmi3_shim_without_a_libpython_logs_why_and_instantiation_fails(built_fmus, chost3, tmp_path):
    folder = _unzipped(_fmu3(built_fmus, "LegSeaPlant"), tmp_path / "plant")
    in_csv, _ = _inputs("LegSeaPlant", tmp_path)
    missing = tmp_path / "libpython3.99.so.1.0"
    p = subprocess.run([str(chost3), str(folder), str(in_csv), str(tmp_path / "o.csv"), "--step", "0.001",
                        "--stop", "0.01"], capture_output=True, text=True, env={"LEGSEA_LIBPYTHON": str(missing)})
    assert p.returncode == 1, (p.returncode, p.stderr)     # 1: the FMU failed; not a signal (no crash)
    assert f"[ERROR] host: legsea_pyshim: no libpython could be loaded: LEGSEA_LIBPYTHON={missing} (" in p.stderr
    assert "No such file or directory" in p.stderr and "Set LEGSEA_LIBPYTHON to a shared libpython" in p.stderr
    assert p.stderr.rstrip().endswith("fmi3host: error: fmi3InstantiateCoSimulation failed"), p.stderr


def test_fmi3_shim_override_and_verbose_mode(built_fmus, chost3, tmp_path):
    """LEGSEA_LIBPYTHON names the library; PYTHONHOME is derived from its prefix."""
    from legsea_tools.shim import interpreter
    lib = interpreter()["libpython"]
    host, ref, p = _run_in_fmi3host(_fmu3(built_fmus, "GaitReference"), "GaitReference", chost3, tmp_path,
                                    env={"LEGSEA_LIBPYTHON": lib, "LEGSEA_PYSHIM_VERBOSE": "1"})
    home = interpreter()["home"]     # the prefix the library lives in, whatever its layout
    assert f"[OK] host: legsea_pyshim: loaded {lib} globally; PYTHONHOME={home}" in p.stderr, p.stderr
    _bit_for_bit(host, ref, "GaitReference")


def test_fmi3_shim_inside_a_python_host_loads_nothing(built_fmus, tmp_path):
    """In fmpy (a Python process) the FMI 3 shim finds the C API already there: no second libpython."""
    code = ("import sys, fmpy; r = fmpy.simulate_fmu(sys.argv[1], stop_time=0.01, output_interval=0.001,"
            " fmi_type='CoSimulation', logger=lambda *a: print(a[-1].decode() if isinstance(a[-1], bytes)"
            " else a[-1]), debug_logging=True); print('rows', len(r)); " + LEAVE_AFTER_OUTPUT)
    p = subprocess.run([sys.executable, "-c", code, str(_fmu3(built_fmus, "GaitReference"))],
                       capture_output=True, text=True, cwd=tmp_path,
                       env={**os.environ, "LEGSEA_PYSHIM_VERBOSE": "1"})
    assert p.returncode == 0, p.stderr
    assert "legsea_pyshim: the host process already has the Python C API; nothing loaded" in p.stdout, p.stdout
    assert "rows 11" in p.stdout


def test_in_fmpy_the_shimmed_fmi3_build_gives_pythonfmu3s_own_results(built_fmus, tmp_path):
    """The shim changes nothing in a Python host: fmpy's run of the FMU equals, bit for bit, its
    run of the same FMU with pythonfmu3's binary put back (what the FMI 3 build was before)."""
    from fmpy import simulate_fmu
    kw = dict(stop_time=0.5, output_interval=1e-3, fmi_type="CoSimulation", start_values={"phi0": 0.25})
    shimmed = simulate_fmu(str(_fmu3(built_fmus, "LegSeaPlant")), **kw)
    plain = simulate_fmu(str(_plain3(built_fmus, tmp_path)), **kw)
    assert shimmed.dtype.names == plain.dtype.names and len(shimmed) == 501
    for n in plain.dtype.names:
        assert np.array_equal(shimmed[n], plain[n]), n
    assert shimmed["phi"][0] == 0.25
