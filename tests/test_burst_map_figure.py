"""The bursting map's figure reads the map's table rows as legsea_tools.burst_map writes them."""
import math

from legsea_tools import burst_map, burst_map_figure

ROWS = [
    {"step_ms": 1.0, "mode": "difference", "algorithm": "gauss-seidel", "adaptation": "on", "status": "ok",
     "burst": 1.0, "burst_time_s": 18.91, "burst_cycles": 148, "cycle_max_e1_last": 2.16e-4, "max_abs_e1_after": 0.0151},
    {"step_ms": 0.25, "mode": "model", "algorithm": "jacobi", "adaptation": "off", "status": "ok",
     "burst": 0.0, "burst_time_s": math.nan, "burst_cycles": 0, "cycle_max_e1_last": 1e-3, "max_abs_e1_after": 0.017},
    {"step_ms": 2.0, "mode": "filtered", "algorithm": "jacobi", "adaptation": "off", "status": "failed",
     "message": "non-finite state at t=4.8", "burst": math.nan, "burst_time_s": math.nan, "burst_cycles": math.nan,
     "cycle_max_e1_last": math.nan, "max_abs_e1_after": math.nan},
]


def test_the_figure_reads_each_kind_of_cell_of_the_written_table(tmp_path):
    found = burst_map_figure.cells(burst_map.table(ROWS))
    assert found[(1.0, "difference", "gauss-seidel", "on")] == 18.9
    assert found[(0.25, "model", "jacobi", "off")] == math.inf
    assert math.isnan(found[(2.0, "filtered", "jacobi", "off")])
    assert len(found) == 3
    out = tmp_path / "map.png"
    assert burst_map_figure.main([str(tmp_path / "missing.md"), str(out)]) == 2
    (tmp_path / "t.md").write_text(burst_map.table(ROWS))
    assert burst_map_figure.main([str(tmp_path / "t.md"), str(out)]) == 0 and out.stat().st_size > 1000
