"""Every hand-written mutant (tests/mutants/mutants.py) still finds its pattern: a refactor that
moves the code a mutant targets must re-point it in the same change, instead of leaving
`make mutants` to report it as "not found" long after (the supply limit's change of the
plant's right-hand side did exactly that)."""
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "mutants"))
import mutants as M  # noqa: E402


def test_every_mutant_pattern_is_found_in_its_file():
    missing = [(m["name"], m["file"]) for m in M.MUTANTS if (ROOT / m["file"]).read_text().count(m["old"]) == 0]
    assert not missing, missing


def test_every_mutant_changes_something_and_names_a_test_group():
    bad = [m["name"] for m in M.MUTANTS if m["old"] == m["new"] or m["group"] not in M.GROUPS]
    assert not bad, bad
    names = [m["name"] for m in M.MUTANTS]
    assert len(names) == len(set(names))
