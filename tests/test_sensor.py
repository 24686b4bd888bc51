"""The NoisySensor (legsea_core.sensor, components.SENSOR): the generator, the rounding, the
reproducibility of a noisy run and its transparency when off."""
import math

import numpy as np
import pytest

from legsea_core import sensor
from legsea_core.errors import ParameterError
from legsea_core.sensor import SensorParams, gaussian, measure, quantize


def test_splitmix64_is_the_published_generator():
    # SplitMix64 from state 0: its first two outputs (Vigna's reference splitmix64.c)
    assert sensor._splitmix64(0) == 0xE220A8397B1DCDAF
    assert sensor._splitmix64(0x9E3779B97F4A7C15) == 0x6E789E6AA1B965F4


def test_encoder_rounding_by_hand():
    q = math.pi / 4                       # 8 counts per revolution
    assert quantize(0.40, 8) == q         # 0.40 / q = 0.509 -> 1 count
    assert quantize(0.39, 8) == 0.0       # 0.497 -> 0 counts
    assert quantize(-0.40, 8) == -q       # -0.509 -> -1 count
    assert quantize(0.123456, 0) == 0.123456   # 0 counts: no rounding
    assert quantize(0.2, 16384) == pytest.approx(0.2, abs=math.pi / 16384)


def test_the_gaussians_are_standard_normal_and_independent():
    z = np.array([[gaussian(3, k, c) for c in range(2)] for k in range(20000)])
    assert abs(z[:, 0].mean()) < 0.03 and abs(z[:, 0].std() - 1.0) < 0.02
    assert abs(np.corrcoef(z[:, 0], z[:, 1])[0, 1]) < 0.03
    assert abs(np.corrcoef(z[:-1, 0], z[1:, 0])[0, 1]) < 0.03   # sample to sample
    assert np.mean(np.abs(z[:, 0]) > 1.96) == pytest.approx(0.05, abs=0.006)


def test_same_seed_same_noise_other_seed_other_noise():
    assert gaussian(7, 123, 2) == gaussian(7, 123, 2)
    assert gaussian(7, 123, 2) != gaussian(8, 123, 2)
    assert gaussian(7, 123, 2) != gaussian(7, 124, 2) != gaussian(7, 123, 1)


def test_measure_adds_each_channels_noise_and_rounds_the_angle():
    u = (0.2, 0.1, 0.3, -0.5)
    k = sensor.constants(SensorParams())
    assert measure(k, 5, u) == u                         # all off: the true values, exactly
    p = SensorParams(seed=4, sigma_phi=1e-3, sigma_phi_dot=2e-3, sigma_tau=3e-3, sigma_tau_dot=4e-3,
                     encoder_counts=4096)
    y = measure(sensor.constants(p), 9, u)
    assert y[0] == quantize(0.2 + 1e-3 * gaussian(4, 9, 0), 4096)
    for c, s in ((1, 2e-3), (2, 3e-3), (3, 4e-3)):
        assert y[c] == u[c] + s * gaussian(4, 9, c)


@pytest.mark.parametrize("bad", [dict(seed=1.5), dict(seed=-1.0), dict(seed=2.0 ** 53), dict(sigma_phi=-1e-3),
                                 dict(encoder_counts=math.nan)])
def test_bad_parameters_are_refused(bad):
    with pytest.raises(ParameterError, match=f"`{next(iter(bad))}`"):
        SensorParams(**bad)


# ------------------------------------------------------------------ the FMU in walking_noisy.ssd

@pytest.fixture(scope="module")
def noisy(built_fmus, tmp_path_factory):
    from legsea_tools import ROOT
    text = (ROOT / "scenarios" / "walking_noisy.ssd").read_text().replace('source="../fmus/', f'source="{built_fmus}/')
    p = tmp_path_factory.mktemp("noisy") / "walking_noisy.ssd"
    p.write_text(text)
    return p


def _run(path, stop=1.0, **over):
    from cosim import load_system, simulate
    r = simulate(load_system(str(path)), stop=stop, overrides={f"sensor.{k}": str(v) for k, v in over.items()} or None)
    assert r.ok, r.message
    return r.df


@pytest.mark.fmu
def test_a_noisy_run_is_reproducible_bit_for_bit_and_the_seed_matters(noisy):
    a, b, c = _run(noisy), _run(noisy), _run(noisy, seed=2)
    assert a.equals(b)
    assert (a["controller.U_eq"] != c["controller.U_eq"]).any()
    # the noise the controller sees has the sensor's sigma; the angle is off by at most half a count + noise
    d = a["sensor.phi_dot"] - a["plant.phi_dot"]
    assert d.std() == pytest.approx(1e-3, rel=0.1)
    assert (a["sensor.phi"] - a["plant.phi"]).abs().max() < math.pi / 16384 + 5e-4
    assert (a["sensor.phi"] - a["controller.e1"] - a["controller.xm1"]).abs().max() < 1e-15   # e1 = x1_m - xm1


@pytest.mark.fmu
def test_the_sensor_switched_off_is_walking_ssd_bit_for_bit(noisy, walking_ssd):
    from cosim import load_system, simulate
    off = _run(noisy, sigma_phi=0, sigma_phi_dot=0, sigma_tau=0, encoder_counts=0)
    ref = simulate(load_system(str(walking_ssd)), stop=1.0).df
    for col in ("plant.phi", "plant.tau_sea", "controller.U_eq", "controller.Kr"):
        assert (off[col].to_numpy() == ref[col].to_numpy()).all(), col


def test_the_noise_and_excitation_studies_refuse_bad_input_with_exit_2(capsys):
    from legsea_tools import excitation, noise_study
    assert noise_study.main(["--modes", "difference,bogus"]) == 2
    assert noise_study.main(["--levels", "1e-3,-1"]) == 2
    assert excitation.main(["--stop", "50"]) == 2
    assert excitation.main(["--refs", "gait,square"]) == 2
    err = capsys.readouterr().err
    assert "noise_study: error:" in err and "excitation: error:" in err and "Traceback" not in err
