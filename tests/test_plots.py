"""Plots as a control engineer reads them: quantity and unit on every
axis, legends outside the curves, a plot window, envelopes for long runs, PID runs too."""
import numpy as np
import pandas as pd
import pytest

from legsea_tools import analysis


def _walk(stop=10.0, step=1e-3, gains=True):
    t = np.round(np.arange(0.0, stop + step / 2, step), 12)
    r = 0.3 + 0.3 * np.cos(2 * np.pi * t)
    d = {"time": t, "reference.r": r, "plant.phi": r - 0.01, "plant.phi_dot": -0.6 * np.pi * np.sin(2 * np.pi * t),
         "plant.tau_sea": 0.4 * np.sin(2 * np.pi * t) + 0.05 * np.sin(2 * np.pi * 28 * t),
         "controller.xm1": r, "controller.xm2": -0.6 * np.pi * np.sin(2 * np.pi * t),
         "controller.U_eq": np.sin(2 * np.pi * t)}
    if gains:
        d.update({g: 0.01 * t for g in analysis.GAINS})
    return pd.DataFrame(d)


@pytest.fixture
def figures(monkeypatch):
    """The matplotlib figures analysis.plot makes, kept open for inspection."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    kept = []
    monkeypatch.setattr(plt, "close", lambda fig=None: kept.append(fig))
    yield kept
    monkeypatch.undo()
    plt.close("all")


def test_every_axis_names_its_quantity_and_unit(tmp_path, figures):
    paths = analysis.plot(_walk(), str(tmp_path))
    assert len(paths) == 4 and all(p.endswith(".png") for p in paths)
    labels = [ax.get_ylabel() for f in figures for ax in f.axes]
    assert "hip angle [rad]" in labels and "SEA torque $\\tau_{SEA}$ [N.m]" in labels
    assert "control input $U_{eq}$ [m/s2]" in labels
    for g, unit in (("Kx1", "N.m/rad"), ("Kx2", "N.m.s/rad"), ("Kr", "N.m/rad"), ("Theta1", "N.m"), ("Theta2", "N.m")):
        assert any(lab.startswith("gain") and lab.endswith(f"[{unit}]") and g[-1] in lab for lab in labels), g
    for f in figures:
        for ax in f.axes:
            assert ax.get_ylabel() and not ax.get_ylabel().startswith("["), ax.get_ylabel()
            leg = ax.get_legend()
            if leg is not None:     # outside the axes: anchored right of them
                assert leg.get_bbox_to_anchor().x0 >= ax.get_window_extent().x1 - 1


def test_plot_window_restricts_the_span(tmp_path, figures):
    analysis.plot(_walk(), str(tmp_path), window=(2.0, 4.0))
    line = figures[0].axes[0].get_lines()[0]
    x = line.get_xdata()
    assert x.min() == pytest.approx(2.0) and x.max() == pytest.approx(4.0)
    assert "(2..4 s)" in figures[0].axes[0].get_title()


def test_long_runs_are_drawn_as_envelopes(tmp_path, figures):
    df = _walk(stop=120.0)
    analysis.plot(df, str(tmp_path))
    ax = figures[2].axes[0]                         # tau_SEA of a 120 s run
    assert len(ax.collections) == 1                 # the min..max band
    x = ax.get_lines()[0].get_xdata()
    assert len(x) == analysis.ENVELOPE_BINS         # not 120001 points
    band = ax.collections[0].get_paths()[0].vertices[:, 1]
    tau = df["plant.tau_sea"].to_numpy()
    assert band.max() == pytest.approx(tau.max(), rel=1e-12) and band.min() == pytest.approx(tau.min(), rel=1e-12)


def test_short_runs_are_plain_lines(tmp_path, figures):
    analysis.plot(_walk(stop=10.0), str(tmp_path))
    assert all(len(ax.collections) == 0 for f in figures for ax in f.axes)


@pytest.mark.parametrize("text, expected", [("0:10", (0.0, 10.0)), (":5", (None, 5.0)), ("590:", (590.0, None)),
                                            (None, (None, None))])
def test_parse_window(text, expected):
    assert analysis.parse_window(text) == expected


@pytest.mark.parametrize("text", ["5", "a:b", "3:1", "0:inf"])
def test_parse_window_rejects(text):
    with pytest.raises(ValueError, match="plot window"):
        analysis.parse_window(text)


def test_a_pid_run_gets_metrics_and_figs_2_to_4(tmp_path, figures):
    df = _walk(gains=False)
    assert analysis.missing_columns(df) == [] and not analysis.has_gains(df)
    m = analysis.metrics(df, 2.0)
    assert "none (the controller is not adaptive)" in analysis.format_metrics(m)
    paths = analysis.plot(df, str(tmp_path))
    assert [p.rsplit("_", 1)[1] for p in paths] == ["angle.png", "errors.png", "torque.png"]


@pytest.mark.parametrize("window, message", [("5", "START:STOP"), ("20:", "starts at or after the run's end")])
def test_cosim_run_rejects_a_bad_plot_window_before_running(window, message, tmp_path):
    import subprocess
    import sys
    p = subprocess.run([sys.executable, "-m", "cosim", "run", "--stop", "10", "--plot-window", window,
                        "--out", str(tmp_path / "w.csv")], capture_output=True, text=True)
    assert p.returncode == 2 and message in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "w.csv").exists()
