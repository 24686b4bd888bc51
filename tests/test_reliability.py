"""The reliability catalogue (docs/reliability.md): bad inputs and faults, as a user meets them.

Every case runs the real command line in a subprocess with TMPDIR and HOME pointed at fresh
folders, and asserts:
- the exit code of the taxonomy (0 ok; 1 failed mid-run with the rows kept, or the work
  found problems; 2 the user's input is wrong; 3 internal bug; 130 interrupted);
- a one-line message on stderr that names the cause, and no traceback;
- the earlier result (results/prev.csv and .json) byte-identical unless the case writes it;
- nothing left in the temporary folder (and no temporary file next to the results).
Most cases are configuration and argument checks that never step an FMU.
"""
import hashlib
import json
import os
import signal
import stat
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.fmu
ROOT = Path(__file__).resolve().parents[1]
PREV_CSV = b'"time","x"\n0.0,1.0\n'
PREV_JSON = b'{"status": "ok", "settings": {}, "previous": true}\n'    # a sidecar cosim wrote


# ----------------------------------------------------------------------------- fixtures

def _broken_copy(src: Path, kind: str, dst: Path) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as z:
        mod = zin.read("resources/slavemodule.txt").decode().strip().splitlines()[0]
        for info in zin.infolist():
            data = zin.read(info.filename)
            if info.filename == f"resources/{mod}.py":
                if kind == "nopy":
                    continue
                if kind == "raise_import":
                    data = b"raise RuntimeError('slave broken at import')\n" + data
                if kind == "raise_init":
                    data += (b"\nfor _v in list(globals().values()):\n"
                             b"    if isinstance(_v, type) and hasattr(_v, 'do_step') and _v.__module__ == __name__:\n"
                             b"        def _broken(self, *a, **k):\n"
                             b"            raise RuntimeError('slave broken at instantiation')\n"
                             b"        _v.__init__ = _broken\n")
            if kind == "nobinary" and info.filename.startswith("binaries/"):
                continue
            z.writestr(info, data)
        if kind == "abs":
            z.writestr("/tmp/cosim-evil.txt", "x")
    return dst


@pytest.fixture(scope="session")
def lab(built_fmus, walking_ssd, tmp_path_factory):
    """Systems and FMUs for the catalogue, made once per session."""
    d = tmp_path_factory.mktemp("lab")
    plant = built_fmus / "LegSeaPlant.fmu"
    fmus = {k: _broken_copy(plant, k, d / f"{k}.fmu")
            for k in ("nopy", "raise_import", "raise_init", "abs", "nobinary")}
    (d / "notzip.fmu").write_text("this is not an FMU")
    fmus["notzip"] = d / "notzip.fmu"
    text = walking_ssd.read_text()
    systems = {"walking": walking_ssd}
    for k, f in fmus.items():
        p = d / f"plant_{k}.ssd"
        p.write_text(text.replace(f"{built_fmus}/LegSeaPlant.fmu", str(f)))
        systems[k] = p
    p = d / "missing.ssd"
    p.write_text(text.replace(f"{built_fmus}/LegSeaPlant.fmu", str(d / "nowhere.fmu")))
    systems["missing"] = p
    head, sep, tail = text.partition("<ssd:Connection ")
    p = d / "nanfactor.ssd"
    end = tail.index("/>")
    p.write_text(head + sep + tail[:end] + '><ssc:LinearTransformation factor="NaN"/></ssd:Connection>'
                 + tail[end + 2:])
    systems["nanfactor"] = p
    p = d / "dup.ssd"
    p.write_text(text.replace('name="controller"', 'name="plant"', 1))
    systems["dup"] = p
    p = d / "nostep.ssd"
    p.write_text(text.replace('stepSize="0.001" ', "").replace('baseStepSize="0.001"', 'baseStepSize=""'))
    systems["nostep"] = p
    p = d / "badxml.ssd"
    p.write_text("<ssd:SystemStructureDescription")
    systems["badxml"] = p
    p = d / "schema.ssd"
    p.write_text(text.replace('<ssd:System name="', '<ssd:System nam="', 1))
    systems["schema"] = p
    p = d / "unconnected.ssd"
    lines = [line for line in text.splitlines() if 'endConnector="U_eq"' not in line]
    p.write_text("\n".join(lines))
    systems["unconnected"] = p
    p = d / "empty.ssp"
    with zipfile.ZipFile(p, "w") as zf:
        zf.writestr("readme.txt", "nothing")
    systems["emptyssp"] = p
    p = d / "walking.ssp"
    with zipfile.ZipFile(p, "w") as zf:
        zf.writestr("SystemStructure.ssd", text.replace(f'source="{built_fmus}/', 'source="resources/'))
        for f in built_fmus.glob("*.fmu"):
            zf.write(f, f"resources/{f.name}")
    systems["ssp"] = p
    ref = d / "ref.csv"
    ref.write_text('"time","a"\n0.0,1.0\n0.5,2.0\n1.0,3.0\n')
    (d / "binary.csv").write_bytes(bytes(range(256)) * 4)          # not text, not Parquet
    (d / "list.json").write_text("[1, 2, 3]\n")                    # JSON, but not a sidecar
    gait = d / "short_gait.csv"        # 1 s of gait: shorter than most runs
    gait.write_text("time,angle\n0,0.2\n0.25,0.4\n0.5,0.3\n0.75,0.1\n1.0,0.2\n")
    systems["short_gait"] = gait       # a file, not a system: only a placeholder for --set
    return {"dir": d, "fmus": fmus, "systems": systems, "ref": ref, "built": built_fmus}


class Run:
    """One catalogue case: a workspace with an earlier result, fresh TMPDIR and HOME."""

    def __init__(self, tmp_path):
        self.ws = tmp_path / "ws"
        self.tmp = tmp_path / "tmp"
        self.home = tmp_path / "home"
        for p in (self.ws / "results", self.tmp, self.home):
            p.mkdir(parents=True)
        self.prev = self.ws / "results" / "prev.csv"
        self.prev.write_bytes(PREV_CSV)
        self.prev.with_suffix(".json").write_bytes(PREV_JSON)
        self.env = dict(os.environ, TMPDIR=str(self.tmp), HOME=str(self.home), COSIM_RESCUE_DIR="")
        self.env.pop("COSIM_DEBUG", None)

    def cmd(self, *args):
        return [sys.executable, "-m", "cosim", *map(str, args)]

    def __call__(self, *args, timeout=120, **kw):
        return subprocess.run(self.cmd(*args), capture_output=True, text=True, cwd=self.ws,
                              env=self.env, timeout=timeout, **kw)

    def untouched(self):
        return (self.prev.read_bytes() == PREV_CSV
                and self.prev.with_suffix(".json").read_bytes() == PREV_JSON)

    def leftovers(self):
        tmp = sorted(os.listdir(self.tmp))
        stray = sorted(str(p.relative_to(self.ws)) for p in self.ws.rglob("*.tmp"))
        return tmp + stray


def one_line(p) -> str:
    lines = [line for line in p.stderr.splitlines()
             if line.strip() and not line.startswith("  t = ") and not line.startswith("building ")]
    assert "Traceback" not in p.stderr, p.stderr
    assert len(lines) == 1, p.stderr
    return lines[0]


def expect(p, code, text, run):
    assert p.returncode == code, (p.returncode, p.stdout, p.stderr)
    line = one_line(p)
    assert text in line, line
    assert run.leftovers() == []
    return line


# ----------------------------------------------------------------------------- exit 2: run arguments

PREV = "results/prev.csv"
RUN_BAD = [
    ("missing-system", ["run", "no/such.ssd"], "does not exist"),
    ("bad-xml", ["run", "{badxml}"], "not well-formed XML"),
    ("schema", ["run", "{schema}"], "SSP 1.0 schema"),
    ("step-zero", ["run", "{walking}", "--step", "0"], "`step` must be positive, got 0.0"),
    ("step-negative", ["run", "{walking}", "--step=-1e-3"], "`step` must be positive"),
    ("step-text", ["run", "{walking}", "--step", "abc"], "invalid float value: 'abc'"),
    ("step-nan", ["run", "{walking}", "--step", "nan"], "`step` must be a finite number, got nan"),
    ("stop-inf", ["run", "{walking}", "--stop", "inf"], "`stop` must be a finite number, got inf"),
    ("start-after-stop", ["run", "{walking}", "--start", "1", "--stop", "0.5"], "`stop` must be greater than `start`"),
    ("partial-step", ["run", "{walking}", "--stop", "0.0105"], "is not a whole number of steps"),
    ("interval-not-multiple", ["run", "{walking}", "--stop", "0.1", "--output-interval", "0.0015"], "whole multiple"),
    ("interval-longer-than-run", ["run", "{walking}", "--stop", "1", "--output-interval", "2"],
     "is longer than the run"),
    ("interval-zero", ["run", "{walking}", "--output-interval", "0"], "`output_interval` must be positive"),
    ("algorithm", ["run", "{walking}", "--algorithm", "newton"], "invalid choice: 'newton'"),
    ("order-missing", ["run", "{walking}", "--order", "plant,controller"], "must name every component exactly once"),
    ("order-twice", ["run", "{walking}", "--order", "plant,plant,controller"], "must name every component"),
    ("set-unknown-var", ["run", "{walking}", "--set", "plant.mass=3"], "'plant' has no variable 'mass'"),
    ("set-wrong-case", ["run", "{walking}", "--set", "plant.d=0.8"], "did you mean 'D'?"),
    ("set-no-value", ["run", "{walking}", "--set", "plant.D"], "expected INSTANCE.VARIABLE=VALUE"),
    ("set-no-instance", ["run", "{walking}", "--set", "D=1"], "expected INSTANCE.VARIABLE=VALUE"),
    ("set-text", ["run", "{walking}", "--set", "plant.D=fast"], "'fast' is not a valid Real value"),
    ("set-nan", ["run", "{walking}", "--set", "plant.D=nan"], "'nan' is not a valid Real value"),
    ("set-ghost", ["run", "{walking}", "--set", "ghost.D=1"], "no component named 'ghost'"),
    ("set-output", ["run", "{walking}", "--set", "plant.phi=1"], "only parameters and inputs can be set"),
    ("set-driven-input", ["run", "{walking}", "--set", "controller.x1=0"], "a value cannot also be set"),
    ("param-rejected-m", ["run", "{walking}", "--stop", "0.1", "--set", "plant.m=-1"],
     "`m` must be positive, got -1.0"),
    ("param-rejected-D", ["run", "{walking}", "--stop", "0.1", "--set", "plant.D=-1"], "initialization failed"),
    # a gait table shorter than the run is refused at initialization (extrapolation = error)
    ("table-shorter-than-run", ["run", "{walking}", "--stop", "2", "--set", "reference.table_file={short_gait}"],
     "t = 2.0 s is outside the reference table's time range [0.0, 1.0] s"),
    ("table-extrapolation-unknown", ["run", "{walking}", "--stop", "0.5", "--set",
                                     "reference.table_file={short_gait}", "--set", "reference.extrapolation=wrap"],
     "`extrapolation` must be one of error, hold, periodic, got 'wrap'"),
    # an internal step count beyond the limit is refused at initialization, not stepped
    ("internal-steps-beyond-limit", ["run", "{walking}", "--stop", "1", "--set", "plant.max_internal_step=1e-9"],
     "`max_internal_step` = 1e-09 would need 1e+09 RK4 steps"),
    ("out-empty", ["run", "{walking}", "--stop", "0.1", "--out", ""], "the output path is empty"),
    ("out-folder", ["run", "{walking}", "--stop", "0.1", "--out", "results"], "is a folder"),
    ("out-trailing-slash", ["run", "{walking}", "--stop", "0.1", "--out", "results/new/"], "is a folder"),
    ("out-is-sidecar", ["run", "{walking}", "--stop", "0.1", "--out", "results/prev.json"],
     "ends in .json, the suffix of the sidecars"),
    ("out-device", ["run", "{walking}", "--stop", "0.1", "--out", "/dev/null"], "is not a regular file"),
    ("out-under-a-file", ["run", "{walking}", "--stop", "0.1", "--out", "results/prev.csv/x.csv"],
     "is not a folder"),
    ("out-fifo", ["run", "{walking}", "--stop", "0.1", "--out", "fifo.csv"], "is not a regular file"),
    ("sidecar-is-folder", ["run", "{walking}", "--stop", "0.1", "--out", "taken.csv"],
     "sidecar"),
    ("budget", ["run", "{walking}", "--stop", "1", "--max-values", "1000"], "more than the budget"),
    ("hang-step", ["run", "{walking}", "--step", "1e-9", "--stop", "100"], "more than the budget"),
    ("transient-too-long", ["run", "{walking}", "--stop", "1", "--transient", "5"], "--transient (5.0 s) must be shorter"),
    ("transient-negative", ["run", "{walking}", "--stop", "1", "--transient", "-1"], "--transient must be a finite number"),
    ("nan-factor", ["run", "{nanfactor}"], "factor='NaN' is not a finite number"),
    ("missing-fmu", ["run", "{missing}"], "nowhere.fmu' does not exist"),
    ("not-a-zip-fmu", ["run", "{notzip}"], "is not a readable FMU (zip) file"),
    ("slave-py-missing", ["run", "{nopy}"], "legsea_plant_slave.py, the slave module named by"),
    ("absolute-zip-entry", ["run", "{abs}"], "zip entries outside the FMU folder"),
    ("no-binary", ["run", "{nobinary}"], "has no binary for this platform"),
    ("slave-raises-at-import", ["run", "{raise_import}", "--stop", "0.1"], "failed in fmi2Instantiate"),
    ("slave-raises-at-init", ["run", "{raise_init}", "--stop", "0.1"], "failed in fmi2Instantiate"),
    ("duplicate-name", ["run", "{dup}"], "component name 'plant' is used twice"),
    ("no-step-size", ["run", "{nostep}"], "no communication step size"),
    ("unconnected", ["run", "{unconnected}"], "input plant.U_eq is not connected"),
    ("ssp-without-ssd", ["run", "{emptyssp}"], "has no SystemStructure.ssd"),
    ("unknown-flag", ["run", "{walking}", "--stpo", "1"], "unrecognized arguments: --stpo"),
    ("no-command-option", ["frobnicate"], "invalid choice: 'frobnicate'"),
]


def _fill(args, lab):
    return [a.format(**{k: str(v) for k, v in lab["systems"].items()}) if isinstance(a, str) else a
            for a in args]


@pytest.mark.parametrize("name, args, text", RUN_BAD, ids=[c[0] for c in RUN_BAD])
def test_bad_run_input_is_exit_2_and_touches_nothing(lab, tmp_path, name, args, text):
    run = Run(tmp_path)
    if name == "out-fifo":
        os.mkfifo(run.ws / "fifo.csv")
    if name == "sidecar-is-folder":
        (run.ws / "taken.json").mkdir()
    args = _fill(args, lab)
    if args[0] == "run" and "--out" not in args:
        args += ["--out", PREV]
    p = run(*args)
    line = expect(p, 2, text, run)
    assert run.untouched()
    if name == "missing-fmu":
        assert "is not connected" not in line          # the cause only, no follow-on noise
    if name == "out-device":
        assert stat.S_ISCHR(os.stat("/dev/null").st_mode) and not os.path.exists("/dev/null.json")
    if name == "out-fifo":
        assert stat.S_ISFIFO(os.stat(run.ws / "fifo.csv").st_mode)


# ----------------------------------------------------------------------------- other commands

OTHER = [
    ("check-ok", ["check", "{walking}"], 0, None),
    ("check-param-rejected", ["check", "{walking}", "--set", "plant.m=-1"], 2, "`m` must be positive"),
    ("check-slave-py-missing", ["check", "{nopy}"], 2, "slave module named by"),
    ("check-slave-raises-at-init", ["check", "{raise_init}"], 2, "failed in fmi2Instantiate"),
    ("check-slave-raises-at-import", ["check", "{raise_import}"], 2, "failed in fmi2Instantiate"),
    ("check-set-malformed", ["check", "{walking}", "--set", "plant.D"], 2, "INSTANCE.VARIABLE=VALUE"),
    ("check-missing-fmu", ["check", "{missing}"], 2, "does not exist"),
    ("validate-ok", ["validate", "{fmu_plant}"], 0, None),
    ("validate-missing", ["validate", "nothing.fmu"], 2, "no such file: nothing.fmu"),
    ("validate-not-zip", ["validate", "{fmu_notzip}"], 1, None),
    ("validate-abs-entry", ["validate", "{fmu_abs}"], 1, None),
    ("validate-slave-py-missing", ["validate", "{fmu_nopy}"], 1, None),
    ("doctor-ok", ["doctor", "{fmu_plant}"], 0, None),
    ("doctor-missing", ["doctor", "nothing.fmu"], 2, "no such file or folder"),
    ("doctor-slave-py-missing", ["doctor", "{fmu_nopy}"], 1, "1 problem(s) found"),
    ("doctor-slave-raises-at-init", ["doctor", "{fmu_raise_init}"], 1, "1 problem(s) found"),
    ("doctor-abs-entry", ["doctor", "{fmu_abs}"], 1, "1 problem(s) found"),
    ("doctor-not-zip", ["doctor", "{fmu_notzip}"], 1, "1 problem(s) found"),
    ("compare-same", ["compare", "{ref}", "{ref}"], 0, None),
    ("compare-missing", ["compare", "nothing.csv", "{ref}"], 2, "nothing.csv"),
    ("compare-negative-tol", ["compare", "{ref}", "{ref}", "--rtol-y", "-1"], 2, "--rtol-y must be a finite number >= 0"),
    ("compare-nan-tol", ["compare", "{ref}", "{ref}", "--atol-y", "nan"], 2, "--atol-y must be a finite number"),
    ("compare-bad-window", ["compare", "{ref}", "{ref}", "--window", "a:b"], 2, "--window 'a:b'"),
    ("compare-bad-tol", ["compare", "{ref}", "{ref}", "--tol", "x"], 2, "--tol 'x'"),
    ("compare-bad-map", ["compare", "{ref}", "{ref}", "--map", "x"], 2, "--map 'x'"),
    # user mistakes that were exit 3 (internal error)
    ("compare-binary-file", ["compare", "{binary}", "{ref}"], 2, "binary.csv: not a text CSV (byte 128 is not UTF-8)"),
    ("compare-nominals-list", ["compare", "{ref}", "{ref}", "--nominals-from", "{listjson}"], 2,
     "expected the JSON sidecar of a `cosim run` (an object with \"components\"), got list"),
    ("compare-nominals-missing", ["compare", "{ref}", "{ref}", "--nominals-from", "none.json"], 2,
     "--nominals-from 'none.json': no such file"),
    ("compare-report-onto-file", ["compare", "{ref}", "{ref}", "--report", "results/prev.csv"], 2,
     "--report 'results/prev.csv' exists and is not a folder"),
    ("compare-report-dev-full", ["compare", "{ref}", "{ref}", "--report", "/dev/full"], 2,
     "--report '/dev/full' exists and is not a folder"),
    ("compare-report-into-other-files", ["compare", "{ref}", "{ref}", "--report", "results"], 2,
     "is a folder that is not an earlier report"),
    ("compare-report-holds-the-input", ["compare", "rep/a.csv", "{ref}", "--report", "rep"], 2,
     "--report 'rep' holds 'rep/a.csv', an input of the comparison"),
    # /dev/null was "no such file"
    ("compare-dev-null", ["compare", "/dev/null", "{ref}"], 2, "/dev/null: empty file"),
    ("bench-repeats-0", ["bench", "--repeats", "0"], 2, "--repeats must be at least 1, got 0"),
    ("bench-step-0", ["bench", "--step", "0"], 2, "--step must be a finite number > 0"),
    ("bench-stop-nan", ["bench", "--stop", "nan"], 2, "--stop must be a finite number > 0"),
    ("bench-step-longer", ["bench", "--stop", "0.001", "--step", "0.01"], 2, "must not be longer than --stop"),
    ("stability-stop-0", ["stability", "--stop", "0"], 2, "--stop must be a finite number > 2"),
    ("stability-bound-negative", ["stability", "--bound", "-1"], 2, "--bound must be a finite number > 0"),
    ("study-stop-1", ["study", "--stop", "1"], 2, "--stop must be a finite number > 2"),
    ("study-out-is-file", ["study", "--out", "results/prev.csv"], 2, "is not a folder"),
    ("build-unknown-flag", ["build", "--fast"], 2, "unrecognized arguments: --fast"),
]


@pytest.mark.parametrize("name, args, code, text", OTHER, ids=[c[0] for c in OTHER])
def test_other_commands_follow_the_taxonomy(lab, tmp_path, name, args, code, text):
    run = Run(tmp_path)
    subs = {k: str(v) for k, v in lab["systems"].items()}
    subs.update({f"fmu_{k}": str(v) for k, v in lab["fmus"].items()})
    subs["fmu_plant"] = str(lab["built"] / "LegSeaPlant.fmu")
    subs["ref"] = str(lab["ref"])
    subs["binary"], subs["listjson"] = str(lab["dir"] / "binary.csv"), str(lab["dir"] / "list.json")
    if name == "compare-report-holds-the-input":      # an earlier report that holds the test file
        (run.ws / "rep").mkdir()
        for f in ("index.html", "summary.json"):
            (run.ws / "rep" / f).write_text("{}")
        (run.ws / "rep" / "a.csv").write_bytes(lab["ref"].read_bytes())
    p = run(*[a.format(**subs) for a in args])
    assert p.returncode == code, (p.stdout, p.stderr)
    assert "Traceback" not in p.stderr
    if text is not None:
        assert text in one_line(p)
    assert run.leftovers() == [] and run.untouched()


# ----------------------------------------------------------------------------- runs that write

def _sidecar(data: Path) -> Path:
    """cosim.results.sidecar_path: x.csv -> x.json, any other name x.parquet -> x.parquet.json."""
    return data.with_suffix(".json") if data.suffix == ".csv" else data.with_name(data.name + ".json")


def _pair_is_consistent(csv: Path) -> dict:
    side = json.loads(_sidecar(csv).read_text())
    assert side["csv_sha256"] == hashlib.sha256(csv.read_bytes()).hexdigest()
    assert side["rows"] == len(csv.read_bytes().splitlines()) - 1
    return side


def test_a_run_streams_a_csv_byte_identical_to_the_reference(lab, tmp_path):
    run = Run(tmp_path)
    p = run("run", lab["systems"]["walking"], "--stop", "10", "--output-interval", "0.01",
            "--out", PREV, "--quiet")
    assert p.returncode == 0, p.stderr
    # the reference predates the gait's r_dddot output, the disturbance source on
    # tau_D (y = 0) and the plant's motor voltage U_v: every other column, byte for byte
    lines = run.prev.read_bytes().splitlines(keepends=True)
    head = lines[0].rstrip(b"\n").split(b",")
    drop = {head.index(b'"reference.r_dddot"'), head.index(b'"disturbance.y"'), head.index(b'"plant.U_v"')}
    stripped = b"".join(b",".join(c for i, c in enumerate(ln.rstrip(b"\n").split(b",")) if i not in drop) + b"\n"
                        for ln in lines)
    assert stripped == (ROOT / "tests" / "data" / "walking_ref.csv").read_bytes()
    side = _pair_is_consistent(run.prev)
    assert side["status"] == "ok" and len(side["run_id"]) == 12
    assert run.leftovers() == []


def test_a_failure_mid_run_keeps_the_rows_exit_1(lab, tmp_path):
    run = Run(tmp_path)
    p = run("run", lab["systems"]["walking"], "--step", "0.05", "--stop", "5", "--out", PREV)
    assert p.returncode == 1
    assert "component 'plant' failed in fmi2DoStep at t=" in one_line(p)
    side = _pair_is_consistent(run.prev)
    assert side["status"] == "failed" and side["rows"] == side["steps"] + 1
    assert run.leftovers() == []


def test_an_ssp_run_leaves_nothing_behind(lab, tmp_path):
    run = Run(tmp_path)
    p = run("run", lab["systems"]["ssp"], "--stop", "0.1", "--out", "results/new/ssp.csv", "--no-plots")
    assert p.returncode == 0, p.stderr
    _pair_is_consistent(run.ws / "results" / "new" / "ssp.csv")
    assert run.leftovers() == [] and run.untouched()


def test_a_symlinked_output_updates_the_file_it_names(lab, tmp_path):
    run = Run(tmp_path)
    target = run.ws / "results" / "target.csv"
    target.write_text('"time","x"\n0.0,1.0\n')     # an earlier result (anything else is refused)
    (run.ws / "link.csv").symlink_to(target)
    p = run("run", lab["systems"]["walking"], "--stop", "0.1", "--out", "link.csv", "--quiet")
    assert p.returncode == 0, p.stderr
    assert (run.ws / "link.csv").is_symlink() and target.read_text().startswith('"time"')
    _pair_is_consistent(target)


def test_a_full_disk_saves_the_rows_to_a_fallback_or_says_they_are_lost(lab, tmp_path):
    """`ulimit -f`: the CSV cannot grow beyond 64 kB anywhere; exit 1, nothing half-written."""
    import resource
    run = Run(tmp_path)

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (64 * 1024, 64 * 1024))
    p = subprocess.run(run.cmd("run", lab["systems"]["walking"], "--stop", "1", "--out", PREV, "--quiet"),
                       capture_output=True, text=True, cwd=run.ws, env=run.env, preexec_fn=limit, timeout=120)
    assert p.returncode == 1
    assert "File too large" in one_line(p)
    assert run.untouched() and run.leftovers() == []


def test_a_failing_final_replace_saves_the_results_to_a_fallback(lab, tmp_path, monkeypatch, capsys):
    """In-process: the target folder refuses the final rename; the rows go to $COSIM_RESCUE_DIR."""
    import cosim.results as results
    from cosim.cli import main
    run = Run(tmp_path)
    rescue = tmp_path / "rescue"
    rescue.mkdir()
    monkeypatch.setenv("COSIM_RESCUE_DIR", str(rescue))
    monkeypatch.chdir(run.ws)
    real = os.replace

    def replace(a, b):
        if str(b).endswith("prev.csv"):
            raise OSError(30, "Read-only file system")
        return real(a, b)
    monkeypatch.setattr(results.os, "replace", replace)
    rc = main(["run", str(lab["systems"]["walking"]), "--stop", "0.2", "--out", PREV, "--quiet"])
    err = capsys.readouterr().err
    assert rc == 1
    saved = list(rescue.glob("cosim-rescued-*.csv"))
    assert len(saved) == 1 and f"the results were saved to {saved[0]} instead" in err
    assert "Read-only file system" in err
    assert len(saved[0].read_text().splitlines()) == 202
    assert run.prev.read_bytes() == PREV_CSV
    assert [p.name for p in (run.ws / "results").iterdir() if p.name.endswith(".tmp")] == []


def test_concurrent_runs_to_one_name_leave_one_consistent_pair(lab, tmp_path):
    run = Run(tmp_path)
    procs = [subprocess.Popen(run.cmd("run", lab["systems"]["walking"], "--stop", stop, "--out", PREV, "--quiet"),
                              cwd=run.ws, env=run.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
             for stop in ("0.3", "0.4", "0.5")]
    for p in procs:
        p.communicate(timeout=120)
        assert p.returncode == 0
    side = _pair_is_consistent(run.prev)
    assert side["settings"]["stop"] in (0.3, 0.4, 0.5)
    assert run.leftovers() == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGUSR1],
                         ids=["SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT", "SIGUSR1"])
def test_an_interrupt_stops_between_steps_and_writes_the_rows_so_far(lab, tmp_path, sig):
    run = Run(tmp_path)
    p = subprocess.Popen(run.cmd("run", lab["systems"]["walking"], "--stop", "200", "--out", PREV, "--no-plots"),
                         cwd=run.ws, env=run.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_progress(p)
    p.send_signal(sig)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "Traceback" not in err and "Fatal" not in err
    side = _pair_is_consistent(run.prev)
    assert side["status"] == "interrupted" and 0 < side["steps"] < 200000
    assert side["rows"] == side["steps"] + 1
    assert "cosim run: interrupted at t=" in err and f"after {side['steps']} steps" in err
    assert run.leftovers() == []


def test_a_second_interrupt_aborts_at_once_and_touches_nothing(lab, tmp_path):
    run = Run(tmp_path)
    p = subprocess.Popen(run.cmd("run", lab["systems"]["walking"], "--stop", "200", "--out", PREV, "--no-plots"),
                         cwd=run.ws, env=run.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_progress(p)
    p.send_signal(signal.SIGINT)
    time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130
    if "aborted by a second interrupt" in err:       # the first one may already have finished the run
        assert run.untouched()
    else:
        assert _pair_is_consistent(run.prev)["status"] == "interrupted"
    assert run.leftovers() == []


def _wait_for_progress(p, timeout=30.0):
    """Block until the run prints its first progress line (within about a second)."""
    t0 = time.monotonic()
    line = p.stderr.readline()
    while line and not line.startswith("  t = "):
        line = p.stderr.readline()
    assert line.startswith("  t = "), "no progress line"
    assert time.monotonic() - t0 < timeout


def test_progress_appears_within_a_second(lab, tmp_path):
    run = Run(tmp_path)
    p = subprocess.Popen(run.cmd("run", lab["systems"]["walking"], "--stop", "30", "--out", PREV, "--no-plots"),
                         cwd=run.ws, env=run.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # the first progress line comes 0.25 s into the stepping; imports and setup before it
        t0 = time.monotonic()
        _wait_for_progress(p)
        first = time.monotonic() - t0
    finally:
        p.send_signal(signal.SIGINT)
        p.communicate(timeout=60)
    print(f"first progress line after {first:.2f} s")
    assert first < 3.0      # generous on a loaded machine; the design target is 1 s


# ----------------------------------------------------------------------------- the generic master alone

def test_cosim_imports_nothing_of_the_project(lab, tmp_path):
    """With the plugin group emptied, `cosim run` on plain FMUs works and no legsea_* module is loaded."""
    run = Run(tmp_path)
    # a C FMU: pythonfmu FMUs load their own slave modules into the host interpreter
    ssd = run.ws / "native.ssd"
    ssd.write_text(lab["systems"]["walking"].read_text().split("<ssd:Elements>")[0] + f"""<ssd:Elements>
      <ssd:Component name="plant" source="{lab['built']}/LegSeaPlantNative.fmu"/></ssd:Elements>
      </ssd:System></ssd:SystemStructureDescription>""")
    code = """
import sys
from importlib import metadata
real = metadata.entry_points
metadata.entry_points = lambda **kw: [] if kw.get("group") == "cosim.plugins" else real(**kw)
import cosim, cosim.master, cosim.cli, cosim.results, cosim.ssp, cosim.doctor, cosim.compare
print("IMPORTED", sorted(m for m in sys.modules if m.startswith("legsea")))
rc = cosim.cli.main(["run", "native.ssd", "--stop", "0.05", "--step", "0.001", "--out", "x.csv", "--quiet",
                     "--set", "plant.U_eq=0.1", "--set", "plant.tau_D=0"])
bad = sorted(m for m in sys.modules if m.startswith("legsea"))
print("RC", rc, "LOADED", bad)
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=run.ws, env=run.env)
    assert "IMPORTED []" in p.stdout and "RC 0 LOADED []" in p.stdout, (p.stdout, p.stderr)
    assert (run.ws / "x.csv").read_text().startswith('"time","plant.phi"')
    p = subprocess.run([sys.executable, "-c", code.replace('"run", ', '"run", "--transient", "1", ')],
                       capture_output=True, text=True, cwd=run.ws, env=run.env)
    assert "unrecognized arguments: --transient" in p.stderr     # that flag is the plugin's
    assert run.leftovers() == []


def test_a_broken_plugin_is_one_warning_not_a_crash(lab, tmp_path):
    run = Run(tmp_path)
    code = """
from importlib import metadata
class EP:
    name, value = "broken", "nowhere.module:plugin"
    def load(self):
        raise ImportError("No module named 'nowhere'")
real = metadata.entry_points
metadata.entry_points = lambda **kw: [EP()] if kw.get("group") == "cosim.plugins" else real(**kw)
import cosim.cli, sys
sys.exit(cosim.cli.main(["check", %r, "--no-instantiate"]))
""" % str(lab["systems"]["walking"])
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=run.ws, env=run.env)
    assert p.returncode == 0, p.stderr
    assert one_line(p) == ("cosim: warning: plugin 'broken' (nowhere.module:plugin) cannot be loaded: "
                           "ImportError: No module named 'nowhere'")


def test_an_internal_error_is_exit_3_with_a_hint(lab, tmp_path):
    run = Run(tmp_path)
    code = """
import cosim.master, sys
def boom(*a, **k):
    raise ZeroDivisionError("division by zero")
cosim.master.check_system = boom
import cosim.cli
sys.exit(cosim.cli.main(["check", %r]))
""" % str(lab["systems"]["walking"])
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=run.ws, env=run.env)
    assert p.returncode == 3
    line = one_line(p)
    assert line.startswith("cosim check: internal error: ZeroDivisionError: division by zero")
    assert "please report it" in line and "COSIM_DEBUG=1" in line


def test_help_states_the_exit_codes(tmp_path):
    run = Run(tmp_path)
    p = run("--help")
    assert p.returncode == 0
    for code in ("0    success", "1    the work ran and failed", "2    the user's input is wrong",
                 "3    an internal error", "130  interrupted"):
        assert code in p.stdout


# ----------------------------------------------------------------------------- in-process guarantees

def test_the_api_deletes_the_unzipped_fmus_on_every_way_out(lab, tmp_path, monkeypatch):
    import tempfile
    from cosim import load_system, simulate
    tmp = tmp_path / "t"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    spec = load_system(str(lab["systems"]["walking"]))
    assert simulate(spec, stop=0.05).ok                                   # ok
    assert simulate(spec, stop=0.1, overrides={"plant.m": "-1"}).failed_in == "initialization"
    assert simulate(spec, stop=5, step=0.05).status == "failed"            # mid-run

    def interrupt(t, stop):
        raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        simulate(spec, stop=2.0, progress=interrupt)                      # an exception in the loop
    assert os.listdir(tmp) == []
    ssp = load_system(str(lab["systems"]["ssp"]))
    assert len(os.listdir(tmp)) == 1                                      # the unzipped .ssp ...
    del ssp
    import gc
    gc.collect()
    assert os.listdir(tmp) == []                                          # ... lives as long as the spec


# the slaves' per-value finiteness check: tests/test_slaves.py::
# test_non_finite_outputs_are_checked_one_by_one (ComponentSlave, with [inf, -inf])


def test_the_plant_refuses_an_absurd_internal_step_count():
    from legsea_core.errors import ParameterError
    from legsea_core.plant import MAX_SUBSTEPS, substeps
    assert substeps(1e-3, 1e-3) == 1 and substeps(1e-3, 1e-8) == MAX_SUBSTEPS
    with pytest.raises(ParameterError, match=r"`max_internal_step` = 1e-09 would need 1e\+06 RK4 substeps"):
        substeps(1e-3, 1e-9)


@pytest.mark.skipif(not os.environ.get("COSIM_VALGRIND"), reason="slow (about 1 min); set COSIM_VALGRIND=1")
def test_valgrind_finds_no_pythonfmu_exit_read_in_cosim_run(lab, tmp_path):
    """docs/reliability.md: pythonfmu 0.7.0's finalizePythonInterpreter reads freed memory at
    exit; the `cosim` program leaves before the C-level exit handlers run."""
    import shutil
    if not shutil.which("valgrind"):
        pytest.skip("valgrind is not installed")
    run = Run(tmp_path)
    log = tmp_path / "vg.txt"
    env = dict(run.env, PYTHONMALLOC="malloc")
    p = subprocess.run(["valgrind", f"--log-file={log}", sys.executable, "-m", "cosim", "run",
                        lab["systems"]["walking"], "--stop", "0.01", "--out", PREV, "--quiet"],
                       capture_output=True, text=True, cwd=run.ws, env=env, timeout=600)
    assert p.returncode == 0, p.stderr
    text = log.read_text()
    assert "finalizePythonInterpreter" not in text
    assert run.leftovers() == []


# ----------------------------------------------------------------------------- FMUs nobody here wrote
# (the FMI Reference FMUs in ../shared/reference-fmus)

from conftest import REFERENCE_FMUS  # noqa: E402
needs_reference_fmus = pytest.mark.usefixtures("reference_fmus")   # skipped, or failed under CI, without them


@needs_reference_fmus
@pytest.mark.parametrize("version", ["fmi2", "fmi3"])
def test_a_bare_fmu_runs_in_its_default_experiment_exit_0(tmp_path, version):
    run = Run(tmp_path)
    p = run("run", REFERENCE_FMUS / version / "Dahlquist.fmu", "--out", PREV, "--quiet")
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr
    side = _pair_is_consistent(run.prev)
    assert side["status"] == "ok" and side["steps"] == 100 and side["settings"]["step"] == 0.1
    assert run.prev.read_text().splitlines()[0] == '"time","Dahlquist.x"'
    assert run.leftovers() == []


@needs_reference_fmus
@pytest.mark.parametrize("version", ["fmi2", "fmi3"])
def test_a_termination_request_is_an_orderly_end_exit_0(tmp_path, version):
    run = Run(tmp_path)
    p = run("run", REFERENCE_FMUS / version / "Stair.fmu", "--out", PREV, "--quiet")
    assert p.returncode == 0, p.stderr
    assert "component 'Stair' requested termination at t=9.0" in p.stdout
    side = _pair_is_consistent(run.prev)
    assert side["status"] == "ok" and side["terminated"] == {"component": "Stair", "time": 9.0}
    assert run.prev.read_text().splitlines()[-1] == "9.0,10"
    assert run.leftovers() == []


@needs_reference_fmus
def test_a_boolean_connected_to_an_integer_is_exit_2_naming_both(tmp_path):
    run = Run(tmp_path)
    ssd = run.ws / "mismatch.ssd"
    ssd.write_text(f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="mismatch"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription">
  <ssd:System name="mismatch"><ssd:Elements>
    <ssd:Component name="a" source="{REFERENCE_FMUS}/fmi2/Feedthrough.fmu"/>
    <ssd:Component name="b" source="{REFERENCE_FMUS}/fmi3/Feedthrough.fmu"/></ssd:Elements>
  <ssd:Connections><ssd:Connection startElement="a" startConnector="Boolean_output"
      endElement="b" endConnector="Int32_input"/></ssd:Connections></ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="1"/>
</ssd:SystemStructureDescription>
""")
    p = run("run", ssd, "--step", "0.1", "--allow-unconnected", "--out", PREV)
    expect(p, 2, "a.Boolean_output is Boolean but b.Int32_input is Int32", run)
    assert run.untouched()


# ----------------------------------------------------------------------------- what a run may replace

def _own_copies(run, lab):
    """A system, an FMU it uses and a gait table, copied into the workspace (a failing case must
    not destroy the session's shared files)."""
    import shutil
    fmu = run.ws / "fmus" / "plant.fmu"
    fmu.parent.mkdir()
    shutil.copyfile(lab["built"] / "LegSeaPlant.fmu", fmu)
    ssd = run.ws / "my.ssd"
    ssd.write_text(lab["systems"]["walking"].read_text().replace(f"{lab['built']}/LegSeaPlant.fmu", str(fmu)))
    table = run.ws / "gait.csv"
    table.write_text("time,angle\n0,0.2\n0.25,0.4\n0.5,0.3\n0.75,0.1\n1.0,0.2\n")
    return ssd, fmu, table


OUT_REFUSED = [
    # (name, --out, extra arguments, text of the one error line)
    ("out-is-the-system", "my.ssd", [], "is an input of the run (the system file)"),
    ("out-is-an-fmu-of-the-run", "fmus/plant.fmu", [], "is an input of the run (the FMU of component 'plant')"),
    ("out-is-a-table-the-run-reads", "gait.csv", ["--set", "reference.table_file={table}"],
     "is an input of the run (--set reference.table_file)"),
    ("sidecar-is-a-table-the-run-reads", "gait.csv", ["--set", "reference.table_file={table_json}"],
     "sidecar"),
    ("out-is-not-a-result", "results/notes.txt", [], "exists and is not a result (no time column)"),
    ("sidecar-is-not-ours", "results/data.csv", [], "results/data.json' exists and is not a cosim sidecar"),
    ("figure-is-not-ours", "results/w.csv", [], "w_fig2_angle.png' exists and is not a PNG this command wrote"),
    ("out-without-suffix", "results/w", [], "has no suffix; name it 'results/w.csv' or 'results/w.parquet'"),
    ("format-contradicts-suffix", "results/w.csv", ["--format", "parquet"],
     "--format parquet with output 'results/w.csv': the name says csv"),
]


@pytest.mark.parametrize("name, out, extra, text", OUT_REFUSED, ids=[c[0] for c in OUT_REFUSED])
def test_an_output_never_replaces_an_input_or_a_file_the_run_did_not_write(lab, tmp_path, name, out, extra, text):
    run = Run(tmp_path)
    ssd, fmu, table = _own_copies(run, lab)
    (run.ws / "results" / "notes.txt").write_text("my notes\n")
    (run.ws / "results" / "data.json").write_text('{"my": "data"}\n')
    (run.ws / "results" / "w_fig2_angle.png").write_text("not a figure\n")
    table_json = run.ws / "gait.json"                    # a table whose name is gait.csv's sidecar
    table_json.write_text("time,angle\n0,0.2\n1.0,0.2\n")
    watched = {p: p.read_bytes() for p in (ssd, fmu, table, table_json, run.ws / "results" / "notes.txt",
                                           run.ws / "results" / "data.json", run.ws / "results" / "w_fig2_angle.png")}
    args = [a.format(table=table, table_json=table_json) for a in extra]
    p = run("run", ssd, "--stop", "0.5", "--out", out, *args)
    expect(p, 2, text, run)
    assert all(p.read_bytes() == b for p, b in watched.items())
    assert run.untouched()


def test_an_unrelated_json_beside_the_output_is_not_its_sidecar(lab, tmp_path):
    """--out results/notes.txt: the sidecar is notes.txt.json; results/notes.json (not cosim's) stays."""
    run = Run(tmp_path)
    notes = run.ws / "results" / "notes.json"
    notes.write_text('{"mine": true}\n')
    p = run("run", lab["systems"]["walking"], "--stop", "0.1", "--out", "results/notes.txt", "--quiet")
    assert p.returncode == 0, p.stderr
    assert notes.read_text() == '{"mine": true}\n'
    _pair_is_consistent(run.ws / "results" / "notes.txt")
    assert (run.ws / "results" / "notes.txt.json").is_file()


def test_a_run_says_which_earlier_result_it_replaced(lab, tmp_path):
    run = Run(tmp_path)
    p = run("run", lab["systems"]["walking"], "--stop", "0.1", "--out", "results/w.csv", "--no-plots")
    assert p.returncode == 0 and "replaced" not in p.stdout, p.stdout
    created = json.loads((run.ws / "results" / "w.json").read_text())["created"]
    p = run("run", lab["systems"]["walking"], "--stop", "0.2", "--out", "results/w.csv", "--no-plots")
    assert p.returncode == 0, p.stderr
    assert f"replaced results/w.csv (from {created})" in p.stdout.splitlines()


def test_quiet_prints_nothing_on_stdout_for_a_run_that_went_as_asked(lab, tmp_path):
    run = Run(tmp_path)
    p = run("run", lab["systems"]["walking"], "--stop", "0.1", "--out", PREV, "--quiet")
    assert p.returncode == 0 and p.stdout == "" and p.stderr == "", (p.stdout, p.stderr)
    _pair_is_consistent(run.prev)


def test_a_partial_record_names_the_columns_the_metrics_and_the_burst_check_need(lab, tmp_path):
    run = Run(tmp_path)
    p = run("run", lab["systems"]["walking"], "--stop", "0.1", "--out", PREV, "--record", "plant.*,controller.U_eq")
    assert p.returncode == 0, p.stderr
    line = next(ln for ln in p.stdout.splitlines() if "no walking metrics" in ln)
    assert "burst check" in line
    assert "this result has no reference.r, controller.xm1, controller.xm2)" in line


# ----------------------------------------------------------------------------- closed streams

FIGS = ("fig2_angle", "fig3_errors", "fig4_torque", "fig5_gains")


def _written_with_figures(run, stem="w"):
    res = run.ws / "results"
    side = _pair_is_consistent(res / f"{stem}.csv")
    assert side["status"] == "ok"
    for f in FIGS:
        assert (res / f"{stem}_{f}.png").read_bytes().startswith(b"\x89PNG")
    return side


def test_stdout_closed_by_the_reader_costs_nothing(lab, tmp_path):
    """`cosim run ... | head -1`: the reader goes after the first line; the figures are still
    written, exit 0 (the run succeeded), no traceback."""
    run = Run(tmp_path)
    p = subprocess.Popen(run.cmd("run", lab["systems"]["walking"], "--stop", "0.5", "--out", "results/w.csv"),
                         cwd=run.ws, env=run.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.readline()
    p.stdout.close()                                      # as head does after its line
    err = p.stderr.read().decode()
    p.wait(120)
    assert p.returncode == 0, err
    assert "Traceback" not in err and "Broken pipe" not in err and "internal error" not in err, err
    _written_with_figures(run)
    assert run.leftovers() == []


@pytest.mark.parametrize("fd", [1, 2], ids=["stdout-closed", "stderr-closed"])
def test_a_closed_standard_stream_costs_nothing(lab, tmp_path, fd):
    """`>&-` and `2>&-`: exit 0, the results and figures written, and nothing an FMU or the run
    prints lands in the CSV (the first file opened would otherwise get descriptor 1 or 2)."""
    run = Run(tmp_path)
    p = subprocess.run(run.cmd("run", lab["systems"]["walking"], "--stop", "0.5", "--out", "results/w.csv"),
                       cwd=run.ws, env=run.env, capture_output=False, timeout=120,
                       stdout=subprocess.PIPE if fd == 2 else None, stderr=subprocess.PIPE if fd == 1 else None,
                       preexec_fn=lambda: os.close(fd))
    assert p.returncode == 0, (p.stdout, p.stderr)
    if fd == 1:
        assert b"Traceback" not in p.stderr, p.stderr
    _written_with_figures(run)
    assert run.leftovers() == []


# ----------------------------------------------------------------------------- sidecars

def test_csv_and_parquet_of_one_name_have_their_own_sidecars(lab, tmp_path):
    """Concurrent runs to x.csv and x.parquet: each its own consistent pair (x.json, x.parquet.json)."""
    run = Run(tmp_path)
    procs = [subprocess.Popen(run.cmd("run", lab["systems"]["walking"], "--stop", stop, "--out", out, "--quiet"),
                              cwd=run.ws, env=run.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
             for stop, out in (("0.3", "results/x.csv"), ("0.4", "results/x.parquet"))]
    for p in procs:
        p.communicate(timeout=120)
        assert p.returncode == 0
    res = run.ws / "results"
    csv = _pair_is_consistent(res / "x.csv")
    par = json.loads((res / "x.parquet.json").read_text())
    assert csv["settings"]["stop"] == 0.3 and "format" not in csv
    assert par["settings"]["stop"] == 0.4 and par["format"] == "parquet" and par["rows"] == 401
    assert par["csv_sha256"] == hashlib.sha256((res / "x.parquet").read_bytes()).hexdigest()
    assert run.leftovers() == []


def test_an_old_parquet_sidecar_is_still_found(tmp_path):
    from cosim.results import find_sidecar, sidecar_path
    data = tmp_path / "r.parquet"
    data.write_bytes(b"PAR1")
    assert sidecar_path(str(data)) == str(data) + ".json"
    assert sidecar_path(str(tmp_path / "r.csv")) == str(tmp_path / "r.json")
    (tmp_path / "r.json").write_text('{"status": "ok", "format": "parquet"}')
    assert find_sidecar(str(data)) == str(tmp_path / "r.json")            # as older versions wrote it
    (tmp_path / "r.json").write_text('{"status": "ok"}')                  # a CSV's: not this file's
    assert find_sidecar(str(data)) is None


def test_an_output_folder_deleted_mid_run_is_rescued_from_the_open_file(lab, tmp_path):
    """The rows go to the home folder (the temporary file's name is gone with its folder), exit 1."""
    import shutil
    run = Run(tmp_path)
    sub = run.ws / "results" / "sub"
    p = subprocess.Popen(run.cmd("run", lab["systems"]["walking"], "--stop", "12", "--out", "results/sub/x.csv",
                                 "--no-plots"),
                         cwd=run.ws, env=run.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_progress(p)
    shutil.rmtree(sub)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 1, (out, err)
    saved = list(run.home.glob("cosim-rescued-*.csv"))
    assert len(saved) == 1 and f"the results were saved to {saved[0]} instead" in err, err
    side = json.loads(saved[0].with_suffix(".json").read_text())
    assert side["status"] == "ok" and side["rows"] == side["steps"] + 1 == 12001
    assert side["csv_sha256"] == hashlib.sha256(saved[0].read_bytes()).hexdigest()
    assert len(saved[0].read_text().splitlines()) == 12002
    assert "Traceback" not in err and not sub.exists() and run.untouched()
