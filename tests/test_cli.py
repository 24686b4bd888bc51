"""The command line, as a user runs it: one line on bad input, exit codes, files written."""
import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.fmu


def cosim(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "cosim", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd)


def _one_clean_line(p):
    lines = [l for l in p.stderr.splitlines() if l.strip() and not l.startswith("  t = ")]  # progress
    assert len(lines) == 1, p.stderr
    assert "Traceback" not in p.stderr
    return lines[0]


@pytest.mark.parametrize("args, text", [
    (["run", "no/such.ssd"], "does not exist"),
    (["run", "{ssd}", "--set", "plant.mass=3"], "'plant' has no variable 'mass'"),
    (["run", "{ssd}", "--step", "0"], "`step` must be positive"),
    (["run", "{ssd}", "--step=-1e-3"], "`step` must be positive"),
    (["run", "{ssd}", "--start", "1", "--stop", "0.5"], "`stop` must be greater than `start`"),
    (["run", "{ssd}", "--step", "abc"], "invalid float value: 'abc'"),
    (["run", "{bad}"], "not well-formed XML"),
    (["check", "{ssd}", "--set", "plant.D"], "INSTANCE.VARIABLE=VALUE"),
])
def test_bad_input_gives_one_line_and_exit_2(walking_ssd, tmp_path, args, text):
    bad = tmp_path / "bad.ssd"
    bad.write_text("<ssd:System")
    args = [a.format(ssd=walking_ssd, bad=bad) for a in args]
    p = cosim(*args, "--out", tmp_path / "x.csv") if args[0] == "run" else cosim(*args)
    assert p.returncode == 2
    assert text in _one_clean_line(p)


def test_non_positive_mass_is_refused(walking_ssd, tmp_path):
    # a value the FMU rejects at initialization is the user's input: exit 2, nothing written
    p = cosim("run", walking_ssd, "--set", "plant.m=-1", "--stop", "0.1", "--out", tmp_path / "x.csv")
    assert p.returncode == 2
    assert "initialization failed: component 'plant' logged an error: " in _one_clean_line(p)
    assert "`m` must be positive, got -1.0" in _one_clean_line(p)
    assert list(tmp_path.iterdir()) == []


def test_run_writes_fmpy_readable_csv_and_sidecar(walking_ssd, tmp_path):
    out = tmp_path / "res" / "w.csv"
    p = cosim("run", walking_ssd, "--stop", "0.5", "--out", out, "--no-plots")
    assert p.returncode == 0, p.stderr
    header = out.read_text().splitlines()[0]
    assert header.startswith('"time","reference.r"')
    from fmpy.util import read_csv
    data = read_csv(str(out))
    assert len(data) == 501 and "plant.phi" in data.dtype.names
    side = json.loads((tmp_path / "res" / "w.json").read_text())
    assert side["status"] == "ok" and len(side["components"]["plant"]["sha256"]) == 64
    assert side["settings"]["step"] == 1e-3 and "fmpy" in side["versions"]
    assert "max |x1 - xm1|" in p.stdout


def test_failure_mid_run_writes_the_rows_so_far(walking_ssd, tmp_path):
    out = tmp_path / "f.csv"
    p = cosim("run", walking_ssd, "--step", "0.05", "--stop", "5", "--out", out)
    assert p.returncode == 1
    assert "failed in fmi2DoStep at t=" in _one_clean_line(p)
    rows = out.read_text().splitlines()
    assert 2 < len(rows) < 102
    assert json.loads((tmp_path / "f.json").read_text())["status"] == "failed"


def test_check_and_validate(walking_ssd, built_fmus):
    p = cosim("check", walking_ssd)
    assert p.returncode == 0 and "order reference, disturbance, plant, controller" in p.stdout
    p = cosim("validate", built_fmus / "LegSeaPlant.fmu")
    assert p.returncode == 0 and "no problems found" in p.stdout


def test_cosim_run_checks_only_the_fmus_its_system_uses(tmp_path):
    """`cosim run`'s build check (legsea_tools.plugin.prepare) covers the project's FMUs the
    system references, plus the pythonfmu twin a C FMU's build reads; nothing else."""
    from pathlib import Path
    from cosim import load_system
    from legsea_tools import plugin
    root = Path(__file__).resolve().parents[1] / "scenarios"

    def names(ssd):
        return plugin._project_fmus(load_system(str(root / ssd)))
    assert names("walking.ssd") == ["LegSeaPlant", "MracBacksteppingController", "GaitReference", "SignalSource"]
    native = names("walking_native.ssd")
    assert {"LegSeaPlantNative", "MracBacksteppingControllerNative", "GaitReferenceNative",
            "SignalSourceNative"} <= set(native)
    assert {"LegSeaPlant", "MracBacksteppingController", "GaitReference", "SignalSource"} <= set(native)
    assert native.index("LegSeaPlant") < native.index("LegSeaPlantNative")      # the twin first
    hil = names("walking_hil.ssd")
    assert "NetworkBridge" in hil and "LegSeaPlant" not in hil
    # an .ssd outside the project referencing FMUs elsewhere: nothing to build
    other = tmp_path / "x.ssd"
    other.write_text((root / "walking.ssd").read_text().replace('source="../fmus/', f'source="{tmp_path}/'))
    assert plugin._project_fmus(load_system(str(other))) == []


def _edited_fmu(src, dest, edit):
    """A copy of the FMU ``src`` with its modelDescription.xml passed through ``edit``."""
    import zipfile
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = edit(data.decode()).encode()
            zout.writestr(item, data)
    return dest


@pytest.mark.fmu
def test_a_problem_tools_tolerate_is_one_warning_and_validate_lists_it(built_fmus, tmp_path):
    """A unit used and never defined (what OpenModelica 1.13 exports do): fmpy's strict reading
    refuses the file; cosim run reads it anyway with one warning naming kind and count, and
    cosim validate still lists the problem (exit 1)."""
    def edit(xml):
        assert 'unit="Hz"' in xml
        return xml.replace('unit="Hz"', 'unit="furlong"')
    fmu = _edited_fmu(built_fmus / "SignalSourceNative.fmu", tmp_path / "undefined_unit.fmu", edit)
    p = cosim("run", fmu, "--stop", "0.01", "--step", "0.001", "--out", tmp_path / "o.csv", "--no-plots")
    assert p.returncode == 0, p.stderr
    warned = [l for l in p.stderr.splitlines() if "that tools tolerate" in l]
    assert warned == ["cosim: warning: component 'undefined_unit': the modelDescription of undefined_unit.fmu has "
                      "1 problem that tools tolerate (1 undefined unit); read anyway (`cosim validate` lists them)"]
    assert (tmp_path / "o.csv").is_file()
    v = cosim("validate", fmu)
    assert v.returncode == 1 and 'The unit "furlong" of variable "frequency"' in v.stdout, v.stdout


@pytest.mark.fmu
def test_a_guid_the_binary_refuses_is_exit_2_and_one_line(built_fmus, tmp_path):
    import re

    def edit(xml):
        out, n = re.subn(r'guid="[^"]*"', 'guid="{00000000-0000-0000-0000-000000000000}"', xml)
        assert n == 1
        return out
    fmu = _edited_fmu(built_fmus / "SignalSourceNative.fmu", tmp_path / "wrong_guid.fmu", edit)
    p = cosim("run", fmu, "--stop", "0.01", "--step", "0.001", "--out", tmp_path / "g.csv", "--no-plots")
    assert p.returncode == 2
    _one_clean_line(p)
    assert "component 'wrong_guid' failed in fmi2Instantiate: GUID {00000000-0000-0000-0000-000000000000} " \
           "does not match this binary" in p.stderr
    assert not (tmp_path / "g.csv").exists()
