"""A user's own Python process that ran pythonfmu FMUs through the API exits cleanly
(docs/reliability.md, "pythonfmu at process exit"): each pythonfmu library's static interpreter
state is released at interpreter exit, before the C-level exit handlers that used to read (and
decrement a count in) its freed memory."""
import os
import shutil
import subprocess
import sys

import pytest

SCRIPT = r'''
import sys
from cosim import load_system, simulate
import cosim.pythonfmu_exit as inst
r = simulate(load_system(sys.argv[1]), stop=0.01, overrides={"plant.D": 1e308})
assert r.status == "failed", r.status       # a failing run: the plant fails its first step
print("libraries", len(inst.FINALIZERS), flush=True)
if len(sys.argv) > 2:                        # watch the release at exit
    for key, fn in list(inst.FINALIZERS.items()):
        inst.FINALIZERS[key] = lambda fn=fn: (print("released", flush=True), fn())
'''


def _script(tmp_path):
    p = tmp_path / "user.py"
    p.write_text(SCRIPT)
    return str(p)


def test_a_failing_simulate_in_a_users_process_releases_pythonfmu_at_exit(walking_ssd, tmp_path):
    env = dict(os.environ, TMPDIR=str(tmp_path))
    p = subprocess.run([sys.executable, _script(tmp_path), str(walking_ssd), "watch"], capture_output=True,
                       text=True, env=env, timeout=120, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    # walking.ssd: four pythonfmu FMUs (self-loading: the pythonfmu library beside each shim)
    assert p.stdout.splitlines() == ["libraries 4"] + ["released"] * 4, p.stdout
    assert p.stderr == ""


@pytest.mark.skipif(not os.environ.get("COSIM_VALGRIND"), reason="slow (about 1 min); set COSIM_VALGRIND=1")
def test_valgrind_finds_no_pythonfmu_exit_read_in_a_users_process(walking_ssd, tmp_path):
    if not shutil.which("valgrind"):
        pytest.skip("valgrind is not installed")
    log = tmp_path / "vg.txt"
    env = dict(os.environ, TMPDIR=str(tmp_path), PYTHONMALLOC="malloc")
    p = subprocess.run(["valgrind", f"--log-file={log}", sys.executable, _script(tmp_path), str(walking_ssd)],
                       capture_output=True, text=True, env=env, timeout=900, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "libraries 4" in p.stdout
    assert "finalizePythonInterpreter" not in log.read_text()
