"""Measurement noise: the plant's phi, phi', tau_SEA, tau_SEA' as the controller sees them.

The paper's controller reads exact states (x1, x2, z1, z2 of Eqs. 33-58). A real leg measures
them: an incremental encoder on the joint (phi, quantized to its counts), a rate signal (phi')
and the spring's deflection (tau_SEA, Eq. 24). Per sample k (the k-th communication point since
the start; the sensor counts its steps):

    phi_m      = q round((phi + n_phi,k) / q),  q = 2 pi / encoder_counts   (no rounding if 0)
    phi_dot_m  = phi' + n_phidot,k
    tau_sea_m  = tau_SEA + n_tau,k
    tau_dot_m  = tau_SEA' + n_taudot,k

with n_*,k independent zero-mean Gaussians of standard deviations sigma_*. The noise is added
before the rounding (the jitter the encoder's counter sees); with sigma_phi = 0 phi_m is the
encoder's reading of the true angle. The Gaussians come from a counter-based generator: sample
k of channel c is a pure function of (seed, k, c) -- SplitMix64 (Steele, Lea, Flood 2014) of the
three, two uniforms, Box-Muller -- so a run is reproducible bit for bit from its seed, a rolled
back FMU replays the same noise, and the only state is the sample counter k.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import List, Sequence, Tuple

from .errors import ParameterError
from .params import _check_number, _meta, _Validated

MASK = (1 << 64) - 1
CHANNELS = ("phi", "phi_dot", "tau_sea", "tau_sea_dot")
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class SensorParams(_Validated):
    """Noise and quantization of the measured link and SEA states (all off by default)."""
    seed: float = field(default=0.0, metadata=_meta("1", "seed of the noise (an integer, 0 <= seed < 2^53)"))
    sigma_phi: float = field(default=0.0, metadata=_meta("rad", "standard deviation of the angle noise"))
    sigma_phi_dot: float = field(default=0.0, metadata=_meta("rad/s", "standard deviation of the rate noise"))
    sigma_tau: float = field(default=0.0, metadata=_meta("N.m", "standard deviation of the SEA torque noise"))
    sigma_tau_dot: float = field(default=0.0, metadata=_meta(
        "N.m/s", "standard deviation of the SEA torque rate noise"))
    encoder_counts: float = field(default=0.0, metadata=_meta(
        "1", "encoder counts per revolution: phi rounded to 2 pi / counts; 0 = no rounding"))

    def __post_init__(self):
        seed = _check_number("seed", self.seed, nonnegative=True)
        if seed != math.floor(seed) or seed >= 2.0 ** 53:
            raise ParameterError(f"`seed` must be an integer in [0, 2^53), got {self.seed!r}")
        object.__setattr__(self, "seed", seed)
        for name in ("sigma_phi", "sigma_phi_dot", "sigma_tau", "sigma_tau_dot", "encoder_counts"):
            object.__setattr__(self, name, _check_number(name, getattr(self, name), nonnegative=True))


def _splitmix64(z: int) -> int:
    """One output of SplitMix64 for the state z (Steele, Lea, Flood 2014)."""
    z = (z + 0x9E3779B97F4A7C15) & MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return z ^ (z >> 31)


def gaussian(seed: int, k: int, channel: int) -> float:
    """The standard normal of sample k, channel c: Box-Muller of two uniforms in (0, 1] and [0, 1)
    drawn by SplitMix64 from (seed, k, c)."""
    h = _splitmix64(_splitmix64(_splitmix64(seed) ^ k) ^ channel)
    u1 = ((h >> 11) + 1) * (1.0 / 9007199254740992.0)           # (0, 1]
    u2 = (_splitmix64(h) >> 11) * (1.0 / 9007199254740992.0)   # [0, 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(TWO_PI * u2)


def quantize(phi: float, counts: float) -> float:
    """phi rounded to the nearest of the encoder's steps 2 pi / counts (ties up); counts 0: phi."""
    if counts <= 0.0:
        return phi
    q = TWO_PI / counts
    return q * math.floor(phi / q + 0.5)


def constants(p: SensorParams) -> Tuple[int, Tuple[float, float, float, float], float]:
    return int(p.seed), (p.sigma_phi, p.sigma_phi_dot, p.sigma_tau, p.sigma_tau_dot), p.encoder_counts


def measure(k_const, sample: int, u: Sequence[float]) -> Tuple[float, float, float, float]:
    """(phi_m, phi_dot_m, tau_sea_m, tau_sea_dot_m) of sample ``sample`` from the true
    (phi, phi', tau_SEA, tau_SEA') in ``u`` (module docstring). A zero sigma draws nothing."""
    seed, sig, counts = k_const
    y: List[float] = []
    for c in range(4):
        v = u[c]
        if sig[c] > 0.0:
            v = v + sig[c] * gaussian(seed, sample, c)
        y.append(v)
    y[0] = quantize(y[0], counts)
    return y[0], y[1], y[2], y[3]
