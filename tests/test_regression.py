"""The shipped scenarios against their references in tests/data (regenerate: make references)."""
import pytest

from cosim import load_system, simulate
from cosim.compare import compare_frames, read_result, write_report
from legsea_tools.references import DATA, SCENARIOS

pytestmark = pytest.mark.fmu


def _run(walking_ssd, **overrides):
    _, settings = SCENARIOS["walking"]
    r = simulate(load_system(str(walking_ssd)), overrides=overrides or None, **settings)
    assert r.ok, r.message
    return r.df


def test_walking_matches_its_reference(walking_ssd, tmp_path):
    ref = read_result(str(DATA / "walking_ref.csv"))
    c = compare_frames(_run(walking_ssd), ref, keep_arrays=True,
                       test_path="walking (this build)", reference_path="tests/data/walking_ref.csv")
    if not c.passed:
        index = write_report(c, str(tmp_path / "walking_report"), failed_only=True)
        pytest.fail(f"walking moved away from its reference in {len(c.failed)} signal(s) "
                    f"({', '.join(s.name for s in c.failed[:4])}); report: {index}")


def test_a_change_of_physics_is_caught(walking_ssd):
    ref = read_result(str(DATA / "walking_ref.csv"))
    c = compare_frames(_run(walking_ssd, **{"plant.D": "0.6"}), ref)
    failed = {s.name for s in c.failed}
    assert {"plant.phi", "controller.U_eq"} <= failed
