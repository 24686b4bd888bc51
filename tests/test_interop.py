"""Our FMUs in other hosts: libcosim (C++, its own SSP reader) and a C program."""
import json
import os
import subprocess
import sys
import zipfile

import numpy as np
import pandas as pd
import pytest

from conftest import LEAVE_AFTER_OUTPUT, fmpy_like_the_c_host

from cosim import load_system, simulate
from cosim.compare import compare_frames, read_result

pytestmark = pytest.mark.fmu
NAMES = ("LegSeaPlant", "MracBacksteppingController", "GaitReference")
# every pythonfmu FMU cosim build makes (but NetworkBridge, which needs a rig)
PYTHON_FMUS = NAMES + ("PidController", "SignalSource", "SampleDelay", "NoisySensor")


# ------------------------------------------------------------------------------------ libcosim

@pytest.fixture(scope="module")
def libcosim_walking(walking_ssd, tmp_path_factory):
    pytest.importorskip("libcosimpy")
    out = tmp_path_factory.mktemp("libcosim")
    p = subprocess.run([sys.executable, "-m", "cosim.libcosim", str(walking_ssd), "--stop", "2.0",
                        "--out", str(out)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    return read_result(str(out)), json.loads(p.stdout.strip().splitlines()[-1])


def test_libcosim_runs_walking_ssd_and_agrees_with_our_jacobi(walking_ssd, libcosim_walking):
    lc, _ = libcosim_walking
    ours = simulate(load_system(str(walking_ssd)), stop=2.0, algorithm="jacobi").df
    c = compare_frames(lc, ours, test_path="libcosim", reference_path="cosim jacobi")
    assert len(c.signals) == 25   # 22 + reference.r_dddot (tracking mode) + disturbance.y + plant.U_v
    assert c.passed, [(s.name, s.reason) for s in c.failed]


def test_how_far_gauss_seidel_is_from_libcosim(walking_ssd, libcosim_walking, capsys):
    lc, _ = libcosim_walking
    gs = simulate(load_system(str(walking_ssd)), stop=2.0).df
    c = compare_frames(lc, gs)
    d_phi = float(np.max(np.abs(lc["plant.phi"].to_numpy() - gs["plant.phi"].to_numpy())))
    d_u = float(np.max(np.abs(lc["controller.U_eq"].to_numpy() - gs["controller.U_eq"].to_numpy())))
    with capsys.disabled():
        print(f"\n  Gauss-Seidel vs libcosim (Jacobi), 2 s: {len(c.failed)} of {len(c.signals)} signals "
              f"outside the default tube, max |d phi| = {d_phi:.3g} rad, max |d U_eq| = {d_u:.3g}")
    # GS has no one-step delay of U_eq: it differs, but stays close (same loop, same step)
    assert not c.passed and 1e-4 < d_phi < 0.02


# ------------------------------------------------------------------------------------ C host

@pytest.fixture(scope="module")
def chost(tmp_path_factory):
    from cosim.chost import c_compiler, compile_host
    if not c_compiler():
        pytest.skip("no C compiler")
    return compile_host(str(tmp_path_factory.mktemp("chost")))


def _doctor_env(fmu):
    p = subprocess.run([sys.executable, "-m", "cosim", "doctor", "--env", str(fmu)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    return dict(line.split("=", 1) for line in p.stdout.strip().splitlines())


def _inputs(name, tmp_path):
    """A CSV of inputs for each FMU (ZOH samples every 5 ms, inside the loop's stable step)."""
    from legsea_core.closed_loop import simulate as loop
    t = np.round(np.arange(0.0, 0.5 + 1e-12, 0.005), 12)
    if name == "LegSeaPlant":
        df = pd.DataFrame({"time": t, "U_eq": 0.5 * np.sin(7 * t), "tau_D": 0.02 * np.cos(3 * t)})
    elif name == "MracBacksteppingController":
        d = loop(step=0.005, stop=0.5)
        assert d["status"] == "ok"
        df = pd.DataFrame({"time": t, "r": d["reference.r"], "r_dot": d["reference.r_dot"],
                           "r_ddot": d["reference.r_ddot"], "x1": d["plant.phi"], "x2": d["plant.phi_dot"],
                           "z1": d["plant.tau_sea"], "z2": d["plant.tau_sea_dot"]})
    elif name == "SampleDelay":
        df = pd.DataFrame({"time": t, **{f"{n}_in": np.sin((j + 1) * 5 * t + j) for j, n in
                                         enumerate(("phi", "phi_dot", "tau_sea", "tau_sea_dot", "delta",
                                                    "L_sea", "F_sea"))}})
    elif name == "NoisySensor":
        df = pd.DataFrame({"time": t, **{f"{n}_in": np.sin((j + 1) * 5 * t + j) for j, n in
                                         enumerate(("phi", "phi_dot", "tau_sea", "tau_sea_dot"))}})
    else:
        df = pd.DataFrame({"time": t})
    path = tmp_path / f"{name}_in.csv"
    df.to_csv(path, index=False, float_format="%.17g")
    return path, df


_fmpy_like_the_host = fmpy_like_the_c_host      # conftest: the same calls as the C host


def _run_in_c_host(name, built_fmus, chost, tmp_path, env):
    fmu = built_fmus / f"{name}.fmu"
    folder = tmp_path / name
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    in_csv, inputs = _inputs(name, tmp_path)
    out_csv = tmp_path / f"{name}_out.csv"
    sets = {"phi0": 0.25} if name == "LegSeaPlant" else {}
    cmd = [str(chost), str(folder), str(in_csv), str(out_csv), "--step", "0.001", "--stop", "0.5"]
    for k, v in sets.items():
        cmd += ["--set", f"{k}={v!r}"]
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    assert p.returncode == 0, p.stderr
    host = read_result(str(out_csv))
    ref = _fmpy_like_the_host(fmu, inputs, 0.001, 0.5, sets)
    assert len(host) == len(ref) == 501
    for c in ref.columns:
        np.testing.assert_allclose(host[c].to_numpy(), ref[c].to_numpy(), rtol=1e-14, atol=1e-300,
                                   err_msg=f"{name}.{c}")


@pytest.mark.parametrize("name", PYTHON_FMUS)
def test_c_host_runs_each_fmu_like_fmpy_with_an_empty_environment(name, built_fmus, chost, tmp_path):
    """The self-loading shim: no LD_PRELOAD, no PYTHONHOME, no PATH (``env -i``)."""
    assert _doctor_env(built_fmus / f"{name}.fmu") == {}     # doctor: nothing needed
    _run_in_c_host(name, built_fmus, chost, tmp_path, env={})


def _plain(built_fmus, tmp_path):
    """LegSeaPlant.fmu as pythonfmu made it: its original binary back in place, no shim."""
    dst = tmp_path / "plain" / "LegSeaPlant.fmu"
    dst.parent.mkdir()
    with zipfile.ZipFile(built_fmus / "LegSeaPlant.fmu") as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename in ("binaries/linux64/LegSeaPlant.so", "resources/legsea_pyshim.txt",
                                 "sources/legsea_pyshim.c", "sources/legsea_pyshim_core.h",
                                 "sources/legsea_pyshim_slaves.h"):
                continue
            if item.filename == "binaries/linux64/LegSeaPlant_pythonfmu.so":
                item.filename = "binaries/linux64/LegSeaPlant.so"
            if item.filename == "modelDescription.xml":     # only the shim answers the derivatives
                data = data.replace(b' providesDirectionalDerivative="true"', b"")
            zout.writestr(item, data)
    return dst


def test_c_host_runs_a_plain_pythonfmu_fmu_with_the_doctors_environment(built_fmus, chost, tmp_path):
    plain = _plain(built_fmus, tmp_path)
    env = _doctor_env(plain)
    assert set(env) == {"PYTHONHOME", "LD_PRELOAD"}
    # exactly the environment cosim doctor printed, nothing inherited
    _run_in_c_host("LegSeaPlant", plain.parent, chost, tmp_path, env={"PATH": "/usr/bin:/bin", **env})


def test_c_host_with_a_plain_fmu_and_no_environment_fails_clearly(built_fmus, chost, tmp_path):
    folder = tmp_path / "plant"
    with zipfile.ZipFile(_plain(built_fmus, tmp_path)) as zf:
        zf.extractall(folder)
    in_csv, _ = _inputs("LegSeaPlant", tmp_path)
    p = subprocess.run([str(chost), str(folder), str(in_csv), str(tmp_path / "o.csv"), "--step", "0.001",
                        "--stop", "0.01"], capture_output=True, text=True, env={})
    assert p.returncode == 2 and "undefined symbol" in p.stderr


def test_shim_without_a_libpython_logs_why_and_instantiate_fails(built_fmus, chost, tmp_path):
    folder = tmp_path / "plant"
    with zipfile.ZipFile(built_fmus / "LegSeaPlant.fmu") as zf:
        zf.extractall(folder)
    in_csv, _ = _inputs("LegSeaPlant", tmp_path)
    p = subprocess.run([str(chost), str(folder), str(in_csv), str(tmp_path / "o.csv"), "--step", "0.001",
                        "--stop", "0.01"], capture_output=True, text=True,
                       env={"LEGSEA_LIBPYTHON": str(tmp_path / "libpython3.99.so.1.0")})
    assert p.returncode == 1
    assert "[ERROR]" in p.stderr and "no libpython could be loaded" in p.stderr
    assert "libpython3.99.so.1.0" in p.stderr and "fmi2Instantiate failed" in p.stderr


def test_shim_override_and_verbose_mode(built_fmus, chost, tmp_path):
    """LEGSEA_LIBPYTHON names the library; PYTHONHOME is derived from its prefix."""
    from legsea_tools.shim import interpreter
    folder = tmp_path / "gait"
    with zipfile.ZipFile(built_fmus / "GaitReference.fmu") as zf:
        zf.extractall(folder)
    in_csv, _ = _inputs("GaitReference", tmp_path)
    lib = interpreter()["libpython"]
    p = subprocess.run([str(chost), str(folder), str(in_csv), str(tmp_path / "o.csv"), "--step", "0.001",
                        "--stop", "0.01"], capture_output=True, text=True,
                       env={"LEGSEA_LIBPYTHON": lib, "LEGSEA_PYSHIM_VERBOSE": "1"})
    assert p.returncode == 0, p.stderr
    home = interpreter()["home"]     # the prefix the library lives in, whatever its layout
    assert f"loaded {lib} globally; PYTHONHOME={home}" in p.stderr


@pytest.mark.parametrize("layout", ["lib", "lib/x86_64-linux-gnu", "lib64"])
def test_shim_derives_pythonhome_from_the_librarys_prefix(built_fmus, chost, tmp_path, layout):
    """PREFIX/lib/libpython*, PREFIX/lib/<multiarch>/libpython* (Debian's /usr/lib/x86_64-linux-gnu)
    and PREFIX/lib64/libpython* all give PYTHONHOME=PREFIX (the line is printed before Python starts,
    which fails here: PREFIX has no standard library)."""
    from legsea_tools.shim import interpreter
    real = interpreter()["libpython"]
    prefix = tmp_path / "prefix"
    (prefix / layout).mkdir(parents=True)
    lib = prefix / layout / os.path.basename(real)
    lib.symlink_to(real)
    folder = tmp_path / "gait"
    with zipfile.ZipFile(built_fmus / "GaitReference.fmu") as zf:
        zf.extractall(folder)
    in_csv, _ = _inputs("GaitReference", tmp_path)
    p = subprocess.run([str(chost), str(folder), str(in_csv), str(tmp_path / "o.csv"), "--step", "0.001",
                        "--stop", "0.01"], capture_output=True, text=True, timeout=60,
                       env={"LEGSEA_LIBPYTHON": str(lib), "LEGSEA_PYSHIM_VERBOSE": "1"})
    assert f"loaded {lib} globally; PYTHONHOME={prefix}\n" in p.stderr, p.stderr


def test_shim_inside_a_python_host_loads_nothing(built_fmus, tmp_path):
    """In fmpy (a Python process) the shim finds the C API already there: no second libpython."""
    code = ("import sys, fmpy; r = fmpy.simulate_fmu(sys.argv[1], stop_time=0.01, output_interval=0.001,"
            " logger=lambda *a: print(a[-1].decode() if isinstance(a[-1], bytes) else a[-1]),"
            " debug_logging=True); print('rows', len(r)); " + LEAVE_AFTER_OUTPUT)
    p = subprocess.run([sys.executable, "-c", code, str(built_fmus / "GaitReference.fmu")],
                       capture_output=True, text=True, cwd=tmp_path,
                       env={**os.environ, "LEGSEA_PYSHIM_VERBOSE": "1"})
    assert p.returncode == 0, p.stderr
    assert "already has the Python C API; nothing loaded" in p.stdout
    assert "rows 11" in p.stdout


# ------------------------------------------------------------------------------------ doctor

def _broken(built_fmus, tmp_path, drop=None, replace=None):
    src = built_fmus / "LegSeaPlant.fmu"
    dst = tmp_path / "broken.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            if drop and item.filename.startswith(drop):
                continue
            data = zin.read(item.filename)
            if replace and item.filename == replace[0]:
                data = replace[1]
            zout.writestr(item, data)
    return dst


@pytest.mark.parametrize("kind, expected", [
    (dict(drop="binaries/linux64/"), "no binary binaries/linux64/LegSeaPlant.so"),
    (dict(replace=("modelDescription.xml", b"<fmiModelDescription fmiVersion='2.0'")),
     "modelDescription.xml cannot be read"),
    (dict(drop="resources/legsea_core/"), "does not import with only the standard library"),
    (dict(drop="resources/slavemodule.txt"), "resources/slavemodule.txt is missing"),
])
def test_doctor_names_what_is_wrong(built_fmus, tmp_path, kind, expected):
    bad = _broken(built_fmus, tmp_path, **kind)
    p = subprocess.run([sys.executable, "-m", "cosim", "doctor", str(bad)], capture_output=True, text=True)
    assert p.returncode != 0
    assert expected in p.stdout, p.stdout
    assert "Traceback" not in p.stderr


def test_doctor_on_good_fmus(built_fmus):
    for name in NAMES:
        p = subprocess.run([sys.executable, "-m", "cosim", "doctor", str(built_fmus / f"{name}.fmu")],
                           capture_output=True, text=True)
        assert p.returncode == 0, p.stdout + p.stderr
        assert "self-contained" in p.stdout and "mode: self-loading" in p.stdout
        assert "export LD_PRELOAD=" not in p.stdout


def test_doctor_names_the_plain_mode(built_fmus, tmp_path):
    p = subprocess.run([sys.executable, "-m", "cosim", "doctor", str(_plain(built_fmus, tmp_path))],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "mode: needs LD_PRELOAD" in p.stdout and "export LD_PRELOAD=" in p.stdout


def test_doctor_on_a_shimmed_fmu_whose_libpython_is_elsewhere(built_fmus, tmp_path):
    bad = _broken(built_fmus, tmp_path, replace=("resources/legsea_pyshim.txt",
                                                 b"libpython=/nowhere/libpython3.11.so.1.0\nhome=/nowhere\n"))
    env = _doctor_env(bad)
    assert set(env) == {"LEGSEA_LIBPYTHON", "PYTHONHOME"}
