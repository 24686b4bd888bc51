"""Mutation check: apply hand-written mutants to a copy of the sources, run the relevant tests.

    .venv/bin/python tests/mutants/run.py            (or: make mutants)
    .venv/bin/python tests/mutants/run.py -k geometry -k pid     # names containing either
    .venv/bin/python tests/mutants/run.py --list

Each mutant in ``tests/mutants/mutants.py`` is a text substitution (every
occurrence of a short pattern in one file) and the fast test files that must
catch it. The runner copies the checkout (sources, tests, scenarios, data,
docs) to a temporary folder once, checks that each group's tests pass there
unmutated, then for each mutant writes the mutated file, runs
``pytest -x`` on its tests with ``PYTHONPATH`` and ``$LEGSEA_COSIM_CHECKOUT``
pointing at the copy (so that imports, slave scripts and FMU builds all see
the mutant; no bytecode is written), and restores the file.

The FMUs a test builds carry the copy's mutated packages in ``resources/``; their slaves call
``legsea_fmi.use_bundle`` so that they run that bundle even when an earlier FMU of the session
imported the packages first from a folder since deleted (without it, a submodule such as
``legsea_fmi.fmi3`` was found through the editable install, i.e. in the unmutated checkout).

Verdicts: *killed* (the tests fail), *survived* (they pass: a missing test),
*not found* (the pattern is not in the file any more: the list needs updating
after a refactor; neither a kill nor a survivor). The score is
killed / (killed + survived). Exit status 0 when nothing survives.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))
from mutants import GROUPS, MUTANTS  # noqa: E402

COPY = ("src", "cosim", "tests", "scenarios", "data", "docs", "pyproject.toml", "README.md")
TIMEOUT = 300


def _ignore(folder, names):
    return [n for n in names if n in ("__pycache__", ".pytest_cache", ".hypothesis", "mutants")
            or n.endswith((".fmu", ".pyc", ".egg-info"))]


def _workspace(tmp: Path) -> Path:
    work = tmp / "tree"
    work.mkdir()
    for name in COPY:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, work / name, ignore=_ignore)
        elif src.is_file():
            shutil.copy2(src, work / name)
    return work


def _env(work: Path, tmp: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(work / "src"), str(work)])
    env["LEGSEA_COSIM_CHECKOUT"] = str(work)
    env["LEGSEA_COSIM_HOME"] = str(tmp / "home")
    env["PYTHONDONTWRITEBYTECODE"] = "1"     # a mutant of the same size and second must not hit a stale .pyc
    env.pop("COSIM_DEBUG", None)
    # the shared data beside the real checkout (the copy has none beside it): tests that need
    # the Reference FMUs or the third-party cases run instead of skipping
    shared = ROOT.parent / "shared"
    env.setdefault("COSIM_REFERENCE_FMUS", str(shared / "reference-fmus"))
    env.setdefault("COSIM_THIRD_PARTY", str(shared / "third-party"))
    return env


def _pytest(work: Path, env: dict, tests, tmp: Path):
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
           "--basetemp", str(tmp / "pytest"), *tests]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True, timeout=TIMEOUT)
        rc, out = proc.returncode, proc.stdout + proc.stderr
    except subprocess.TimeoutExpired:
        rc, out = -1, "timeout"
    return rc, out, time.perf_counter() - t0


def _check_imports(work: Path, env: dict) -> None:
    code = ("import cosim, legsea_core, legsea_fmi, legsea_tools.resources as r; "
            "print(cosim.__file__); print(legsea_core.__file__); print(legsea_fmi.__file__); print(r.checkout())")
    out = subprocess.run([sys.executable, "-c", code], cwd=work, env=env, capture_output=True,
                         text=True, check=True).stdout.split()
    for line in out:
        if not Path(line).resolve().is_relative_to(work.resolve()):
            raise SystemExit(f"mutants: {line} is not in the copy {work}; the mutants would not be seen")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-k", dest="select", action="append", default=[],
                    help="run only mutants whose name contains this text (repeatable)")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("-v", "--verbose", action="store_true", help="show the tail of pytest's output per mutant")
    a = ap.parse_args(argv)
    chosen = [m for m in MUTANTS if not a.select or any(s in m["name"] for s in a.select)]
    if a.list:
        for m in chosen:
            print(f"{m['name']:<34} {m['file']:<42} {m['group']}")
        return 0
    if not chosen:
        print("mutants: no mutant matches", file=sys.stderr)
        return 2
    names = [m["name"] for m in MUTANTS]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        print(f"mutants: duplicate names {dup}", file=sys.stderr)
        return 2
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="legsea_mutants_") as tmp:
        tmp = Path(tmp)
        work = _workspace(tmp)
        env = _env(work, tmp)
        _check_imports(work, env)
        for group in sorted({m["group"] for m in chosen}):
            rc, out, dt = _pytest(work, env, GROUPS[group], tmp)
            if rc != 0:
                print(f"mutants: the {group} tests fail before any mutation (exit {rc}):\n{out[-3000:]}",
                      file=sys.stderr)
                return 2
            print(f"baseline {group}: pass in {dt:.1f} s ({' '.join(GROUPS[group])})")
        killed, survived, missing = [], [], []
        for m in chosen:
            path = work / m["file"]
            original = path.read_text()
            n = original.count(m["old"])
            if n == 0:
                missing.append(m["name"])
                print(f"{'NOT FOUND':<10} {m['name']:<34} pattern not in {m['file']}: {m['old']!r}")
                continue
            path.write_text(original.replace(m["old"], m["new"]))
            try:
                rc, out, dt = _pytest(work, env, GROUPS[m["group"]], tmp)
            finally:
                path.write_text(original)
            if rc == 0:
                survived.append(m["name"])
                verdict = "SURVIVED"
            else:
                killed.append(m["name"])
                verdict = "killed" if rc == 1 else ("killed*" if rc > 0 else "timeout")
            print(f"{verdict:<10} {m['name']:<34} {dt:5.1f} s  {m['file']} x{n}")
            if a.verbose or rc == 0:
                tail = [ln for ln in out.strip().splitlines() if ln.strip()][-3:]
                for ln in tail:
                    print(f"           | {ln}")
    total = len(killed) + len(survived)
    print()
    print(f"mutation score: {len(killed)}/{total} killed"
          + (f" ({100 * len(killed) / total:.0f} %)" if total else "")
          + f"; {len(missing)} pattern(s) not found; {time.perf_counter() - t_start:.0f} s")
    if survived:
        print("survivors: " + ", ".join(survived))
    if missing:
        print("pattern not found (update tests/mutants/mutants.py): " + ", ".join(missing))
    print("(killed* = the tests errored rather than failed: the mutant broke an import or a fixture)")
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
