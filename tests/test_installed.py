"""A regular (non-editable) install works: wheel, fresh venv, `cosim build`, `cosim run`, outside the checkout.

The wheel is built from a copy of the checkout (nothing is written into the
checkout), installed with ``--no-deps`` into a fresh venv that sees this
venv's site-packages through a ``.pth`` line (fmpy, pythonfmu, numpy, ... are
not reinstalled; the editable install's import hook there is not activated,
since a ``.pth`` line adds a path but does not process that folder's ``.pth``
files). Everything then runs from a temporary working directory.
"""
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.fmu

ROOT = Path(__file__).resolve().parents[1]
SKIP = {".git", ".venv", "fmus", "results", "build", ".pytest_cache", ".hypothesis", "__pycache__"}
FMUS = ("LegSeaPlant", "MracBacksteppingController", "GaitReference", "PidController",
        "SignalSource", "NetworkBridge", "SampleDelay", "NoisySensor", "LegSeaPlantNative", "MracBacksteppingControllerNative",
        "GaitReferenceNative", "SignalSourceNative", "fmi3/LegSeaPlantNative")


def _ignore(folder, names):
    return [n for n in names if n in SKIP or n.endswith(".egg-info") or n.endswith(".fmu")]


def _run(cmd, **kw):
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=300, **kw)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} exited {proc.returncode}:\n{proc.stderr[-3000:]}"
    return proc


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("installed")
    src = tmp / "src"
    shutil.copytree(ROOT, src, ignore=_ignore)
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--quiet",
          "-w", tmp / "dist", src])
    wheel = next((tmp / "dist").glob("legsea_cosim-*.whl"))
    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv])
    py = venv / "bin" / "python"
    purelib = Path(_run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).stdout.strip())
    (purelib / "zz_base_site.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    _run([sys.executable, "-m", "pip", "--python", py, "install", "--no-deps", "--quiet", wheel])
    work = tmp / "work"
    work.mkdir()
    env = dict(os.environ, LEGSEA_COSIM_HOME=str(tmp / "home"))
    env.pop("PYTHONPATH", None)
    return dict(tmp=tmp, wheel=wheel, venv=venv, py=py, work=work, env=env, home=tmp / "home")


def test_the_wheel_carries_the_build_sources(installed):
    names = set(zipfile.ZipFile(installed["wheel"]).namelist())
    for rel in ("src/plant_fmu/legsea_plant_slave.py", "src/controller_fmu/legsea_mrac_slave.py",
                "src/controller_fmu/legsea_pid_slave.py", "src/reference_fmu/legsea_gait_slave.py",
                "src/signal_fmu/legsea_signal_slave.py", "src/delay_fmu/legsea_delay_slave.py",
                "scenarios/walking_delayed.ssd",
                "src/plant_fmu/legsea_plant_slave3.py", "src/controller_fmu/legsea_mrac_slave3.py",
                "src/controller_fmu/legsea_pid_slave3.py", "src/reference_fmu/legsea_gait_slave3.py",
                "src/signal_fmu/legsea_signal_slave3.py", "scenarios/walking_fmi3.ssd", "src/plant_fmu/legsea_plant_native.c",
                "src/plant_fmu/legsea_plant_native_fmi3.c",
                "src/controller_fmu/legsea_mrac_native.c", "src/reference_fmu/legsea_gait_native.c",
                "src/signal_fmu/legsea_signal_native.c",
                "src/native_common/legsea_sea_kernel.h", "src/native_common/legsea_native_fmi.h",
                "src/native_common/legsea_source_fmi.h",
                "scenarios/walking.ssd", "scenarios/walking_pid.ssd", "scenarios/walking_native.ssd",
                "src/pyshim/legsea_pyshim.c", "src/pyshim/legsea_pyshim3.c", "src/pyshim/legsea_pyshim_core.h",
                "src/pyshim/legsea_pyshim_slaves.h",
                "data/hip_flexion_normative.csv", "docs/fmu/index.html"):
        assert f"legsea_tools/_project/{rel}" in names, rel
    assert {"cosim/chost/fmi2host.c", "cosim/chost/fmi3host.c", "cosim/chost/chost_common.h"} <= names
    # byte-identical copies of the checkout's files
    with zipfile.ZipFile(installed["wheel"]) as zf:
        assert zf.read("legsea_tools/_project/scenarios/walking.ssd") == (ROOT / "scenarios" / "walking.ssd").read_bytes()


def test_the_installed_package_is_not_the_checkout(installed):
    out = _run([installed["py"], "-c",
                "import json, legsea_tools, legsea_core; from legsea_tools import resources as r; "
                "print(json.dumps([legsea_tools.__file__, legsea_core.__file__, str(r.checkout()), "
                "str(r.source('scenarios/walking.ssd')), str(r.fmu_dir())]))"],
               cwd=installed["work"], env=installed["env"]).stdout
    tools, core, co, ssd, fmus = json.loads(out)
    for f in (tools, core, ssd):
        assert Path(f).is_relative_to(installed["venv"]), f
    assert co == "None"
    assert Path(fmus) == installed["home"] / "fmus"


def test_cosim_build_and_run_from_outside_the_checkout(installed):
    cosim = installed["venv"] / "bin" / "cosim"
    work, env, home = installed["work"], installed["env"], installed["home"]
    _run([cosim, "build"], cwd=work, env=env)
    for name in FMUS:
        assert (home / "fmus" / f"{name}.fmu").is_file(), name
    # the default system is the packaged walking.ssd, copied next to the FMUs it references
    assert (home / "scenarios" / "walking.ssd").read_bytes() == (ROOT / "scenarios" / "walking.ssd").read_bytes()
    again = _run([cosim, "build"], cwd=work, env=env).stdout
    assert again.count("up to date") == len(FMUS), again
    _run([cosim, "run", "--stop", "0.05", "--no-plots", "--quiet", "--out", "walk.csv"], cwd=work, env=env)
    import pandas as pd
    df = pd.read_csv(work / "walk.csv")
    assert df.columns[0] == "time"
    assert df["time"].iloc[0] == pytest.approx(0.0, abs=1e-12)
    assert df["time"].iloc[-1] == pytest.approx(0.05, abs=1e-9)
    assert {"plant.phi", "controller.U_eq", "reference.r"} <= set(df.columns)
    assert (work / "walk.json").is_file()
    assert not (work / "fmus").exists()
