"""Isolation mode: FMUs in worker processes. A crashing or hanging FMU (a C FMU written to
misbehave, tests/data/fault_fmu) fails the run with one line naming the FMU, the function,
the time and how its worker ended, and the rows so far are kept; isolated runs equal
in-process runs bit for bit."""
import subprocess
import zipfile
from pathlib import Path

import pytest

from cosim.master import simulate
from cosim.ssp import load_system

pytestmark = pytest.mark.fmu
HERE = Path(__file__).resolve().parent / "data" / "fault_fmu"


@pytest.fixture(scope="module")
def fault_fmu(tmp_path_factory):
    import shutil
    from fmpy import platform
    from cosim.chost import fmi_headers
    cc = shutil.which("cc") or shutil.which("gcc")
    d = tmp_path_factory.mktemp("fault")
    so = d / "fault.so"
    subprocess.run([cc, "-shared", "-fPIC", "-O1", "-I", str(fmi_headers()), str(HERE / "fault.c"), "-o", str(so)],
                   check=True, capture_output=True)
    fmu = d / "Fault.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        zf.write(HERE / "modelDescription.xml", "modelDescription.xml")
        zf.write(so, f"binaries/{platform}/fault.so")
    return fmu


def _run(fmu, fault, **kw):
    spec = load_system(str(fmu))
    return simulate(spec, stop=1.0, step=0.01, overrides={"Fault.fault": fault, "Fault.fault_time": 0.5}, **kw)


@pytest.mark.parametrize("fault, how", [(1, "was killed by signal 11 (SIGSEGV)"),
                                        (2, "was killed by signal 6 (SIGABRT)"),
                                        (3, "exited with code 7"), (4, "was killed by signal 9 (SIGKILL)")],
                         ids=["segfault", "abort", "_exit", "SIGKILL"])
def test_a_crashing_fmu_fails_the_run_and_keeps_the_rows(fault_fmu, fault, how):
    r = _run(fault_fmu, fault, isolate=True)
    assert r.status == "failed" and r.failed_in == "step"
    assert r.message == f"component 'Fault' crashed in fmi2DoStep at t=0.5: its worker process {how}"
    assert len(r.rows) == 51 and r.rows[-1][0] == 0.5 and r.rows[-1][1] == 0.5   # 0 .. 0.5 s


def test_a_hung_fmu_is_stopped_by_the_step_timeout(fault_fmu):
    r = _run(fault_fmu, 5, step_timeout=1.0)              # a timeout implies isolation
    assert r.status == "failed"
    assert r.message == ("component 'Fault' did not return from fmi2DoStep at t=0.5 within 1 s (step timeout); "
                         "its worker process was stopped")
    assert len(r.rows) == 51 and r.settings["isolate"] is True


def test_an_fmu_error_in_a_worker_is_the_same_failure_as_in_process(fault_fmu):
    a, b = _run(fault_fmu, 6), _run(fault_fmu, 6, isolate=True)
    assert a.status == b.status == "failed"
    assert a.message == b.message == "component 'Fault' failed in fmi2DoStep at t=0.5 with fmi2Error: fault 6: refusing the step"
    assert a.rows == b.rows


def test_isolated_runs_equal_in_process_runs_bit_for_bit(walking_ssd):
    spec = load_system(str(walking_ssd))
    a = simulate(spec, stop=0.2)
    b = simulate(spec, stop=0.2, isolate=True)
    assert a.ok and b.ok and a.rows == b.rows


def test_step_timeout_must_be_positive(fault_fmu):
    from cosim import ConfigError
    with pytest.raises(ConfigError, match="`step_timeout` must be a positive number of seconds, got 0"):
        _run(fault_fmu, 0, step_timeout=0)


def test_the_next_run_cleans_what_a_crashed_run_left(fault_fmu, tmp_path, monkeypatch):
    """An in-process crash (here: the FMU SIGKILLs the process) leaves its unzipped FMU in the
    temp folder; the next run removes it and says so."""
    import os
    import sys
    import tempfile
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    code = ("from cosim.master import simulate; from cosim.ssp import load_system; "
            f"simulate(load_system({str(fault_fmu)!r}), stop=1.0, step=0.01, "
            "overrides={'Fault.fault': 4, 'Fault.fault_time': 0.5})")
    p = subprocess.Popen([sys.executable, "-c", code], env=dict(os.environ, TMPDIR=str(tmp_path)))
    assert p.wait(timeout=120) == -9
    left = [n for n in os.listdir(tmp_path) if n.startswith("cosim_fmu_")]
    assert len(left) == 1 and left[0].startswith(f"cosim_fmu_{p.pid}_")
    r = _run(fault_fmu, 0)
    assert r.ok and not [n for n in os.listdir(tmp_path) if n.startswith(f"cosim_fmu_{p.pid}_")]
    assert f"removed 1 unzipped-FMU folder that crashed runs left in the temp folder ({left[0]})" in r.warnings


def test_a_binary_that_needs_a_missing_library_is_one_line_naming_it(fault_fmu, tmp_path):
    """An FMU whose binary links a library the machine lacks (as some exports need
    liblapack.so.3): instantiation fails, exit 2 from the command line, the library named."""
    import shutil
    from fmpy import platform
    from cosim.chost import fmi_headers
    cc = shutil.which("cc") or shutil.which("gcc")
    lib = tmp_path / "libcosimmissing.so"
    (tmp_path / "m.c").write_text("int cosim_missing(void) { return 1; }\n")
    subprocess.run([cc, "-shared", "-fPIC", str(tmp_path / "m.c"), "-o", str(lib)], check=True)
    so = tmp_path / "fault.so"
    subprocess.run([cc, "-shared", "-fPIC", "-I", str(fmi_headers()), str(HERE / "fault.c"), "-o", str(so),
                    "-L", str(tmp_path), "-Wl,--no-as-needed", "-lcosimmissing"], check=True)
    lib.unlink()                                    # now the binary needs a library that is not there
    fmu = tmp_path / "Needs.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        zf.write(HERE / "modelDescription.xml", "modelDescription.xml")
        zf.write(so, f"binaries/{platform}/fault.so")
    r = simulate(load_system(str(fmu)), stop=0.1, step=0.01)
    assert r.status == "failed" and r.failed_in == "instantiation"
    assert r.message == ("instantiation failed: component 'Needs': cannot load its binary: fault.so needs "
                         "libcosimmissing.so: cannot open shared object file: No such file or directory")


def test_the_rows_of_a_run_that_crashed_in_process_are_kept_by_the_next_run(fault_fmu, tmp_path):
    """cosim run without isolation: the FMU SIGKILLs the process at t = 0.5; the rows flushed
    so far stay in the hidden temporary file; the next run to that name keeps them as
    <name>.crashed-<pid>.csv (a readable partial result) and says so."""
    import os
    import sys
    args = [sys.executable, "-m", "cosim", "run", str(fault_fmu), "--stop", "20", "--step", "0.001",
            "--set", "Fault.fault=4", "--set", "Fault.fault_time=12", "--out", "r.csv", "--quiet"]
    p = subprocess.Popen(args, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    p.communicate(timeout=120)
    assert p.returncode == -9
    left = [n for n in os.listdir(tmp_path) if n.endswith(".tmp")]
    assert left == [f".r.csv.{p.pid}-{left[0].split('-')[1]}"] if left else False
    args[args.index("Fault.fault=4")] = "Fault.fault=0"
    q = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert q.returncode == 0, q.stderr
    kept = tmp_path / f"r.crashed-{p.pid}.csv"
    assert f"a run that crashed left its rows in {tmp_path / left[0]}: kept as {kept}" in q.stderr
    lines = kept.read_text().splitlines()
    assert lines[0] == '"time","Fault.y"' and len(lines) > 1000          # the chunks flushed before t = 12 s
    assert float(lines[-1].split(",")[0]) <= 12.0
    assert not [n for n in os.listdir(tmp_path) if n.endswith(".tmp")]


def _cli(fmu, tmp_path, *extra):
    import sys
    return [sys.executable, "-m", "cosim", "run", str(fmu), "--stop", "1", "--step", "0.01", "--out", "r.csv",
            *extra]


def test_cosim_run_isolate_a_segfault_is_exit_1_with_the_rows(fault_fmu, tmp_path):
    p = subprocess.run(_cli(fault_fmu, tmp_path, "--isolate", "--set", "Fault.fault=1", "--set", "Fault.fault_time=0.5"),
                       cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert p.returncode == 1, p.stderr
    assert ("component 'Fault' crashed in fmi2DoStep at t=0.5: its worker process was killed by signal 11 "
            "(SIGSEGV)") in p.stderr and "Traceback" not in p.stderr
    rows = (tmp_path / "r.csv").read_text().splitlines()
    assert len(rows) == 52 and rows[-1].startswith("0.5,")          # header + t = 0 .. 0.5


def test_sigterm_while_an_fmu_hangs_in_isolation_stops_the_run_with_its_rows(fault_fmu, tmp_path):
    """A C FMU blocked in pause() ignores signals; in isolation the master still answers
    SIGTERM (it ends the worker) and writes the rows so far."""
    import signal
    import time
    p = subprocess.Popen(_cli(fault_fmu, tmp_path, "--isolate", "--set", "Fault.fault=5", "--set", "Fault.fault_time=0.5"),
                         cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(10)                                  # the worker is in pause() by now (0.5 s simulated)
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "Traceback" not in err
    import re
    t = re.search(r"interrupted at t=([0-9.]+)", err).group(1)
    assert (tmp_path / "r.csv").read_text().splitlines()[-1].startswith(f"{t},")
    assert t == "0.5"                               # where it hung (unless the machine was too slow to get there)


def test_a_binary_that_does_not_load_leaves_the_working_directory_alone(fault_fmu, tmp_path):
    """fmpy changes into the binary's folder to load it and stays there when the load fails;
    that folder is deleted with the unzipped FMU, and every relative path after it would break."""
    import os
    fmu = tmp_path / "Garbage.fmu"
    from fmpy import platform
    with zipfile.ZipFile(fmu, "w") as zf:
        zf.write(HERE / "modelDescription.xml", "modelDescription.xml")
        zf.writestr(f"binaries/{platform}/fault.so", b"\x7fELF not really")
    before = os.getcwd()
    r = simulate(load_system(str(fmu)), stop=0.1, step=0.01)
    assert r.status == "failed" and "cannot load its binary" in r.message
    assert os.getcwd() == before


def test_an_fmu_that_returns_nan_is_recorded_and_warned_about(fault_fmu):
    r = _run(fault_fmu, 7)
    assert r.ok
    assert any(x != x for x in (row[1] for row in r.rows[-10:]))
    assert "1 output ended not finite: Fault.y (NaN or infinite values are recorded as they are)" in r.warnings
