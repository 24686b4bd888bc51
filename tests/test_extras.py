"""The light core: a command that needs an optional dependency says which extra installs it,
in one line, and what needs none works without it (cosim/util.py)."""
import hashlib
import sys

import pytest

from cosim import ConfigError
from cosim.util import EXTRA_OF, require, sha256_file


@pytest.mark.parametrize("module, extra", [("dask", "sweep"), ("distributed", "sweep"), ("pandas", "plots"),
                                           ("matplotlib", "plots"), ("pyarrow", "parquet"), ("orjson", "fast")])
def test_a_missing_optional_package_names_its_extra(monkeypatch, module, extra):
    monkeypatch.setitem(sys.modules, module, None)          # as if it were not installed
    with pytest.raises(ConfigError) as e:
        require(module, "cosim something")
    assert str(e.value) == (f"cosim something needs {module}, which is not installed: "
                            f"pip install 'legsea-cosim[{extra}]'")
    assert EXTRA_OF[module] == extra


def test_every_extra_named_exists_in_pyproject():
    tomllib = pytest.importorskip("tomllib")            # Python >= 3.11
    from pathlib import Path
    extras = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())[
        "project"]["optional-dependencies"]
    for module, extra in EXTRA_OF.items():
        assert any(r.startswith(module) for r in extras[extra]), (module, extra)
    core = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())["project"]["dependencies"]
    assert sorted(r.split(">")[0].split("<")[0] for r in core) == ["fmpy", "lxml", "numpy", "pythonfmu"]


def test_cosim_sweep_without_dask_is_one_line_exit_2(monkeypatch, capsys, tmp_path):
    from cosim.cli import main
    monkeypatch.setitem(sys.modules, "dask", None)
    assert main(["sweep", str(tmp_path / "any.ssd"), "--grid", "p.a=1,2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["cosim sweep: error: cosim sweep needs dask, which is not installed: "
                   "pip install 'legsea-cosim[sweep]'"]


def test_the_run_report_without_pandas_is_skipped_with_one_line(monkeypatch):
    from legsea_tools import plugin
    monkeypatch.setitem(sys.modules, "pandas", None)
    said = []
    assert plugin.report(None, "x.csv", object(), said.append) is None
    assert said == ["cosim run's report (metrics, figures) needs pandas, which is not installed: "
                    "pip install 'legsea-cosim[plots]' (the result is written)"]


def test_sha256_file_is_the_digest_of_the_bytes_whatever_the_chunk(tmp_path):
    data = bytes(range(256)) * 41 + b"tail"
    p = tmp_path / "f.bin"
    p.write_bytes(data)
    want = hashlib.sha256(data).hexdigest()
    for chunk in (1, 7, 256, 1 << 20):
        assert sha256_file(p, chunk).hexdigest() == want
