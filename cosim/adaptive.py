"""Error-controlled communication steps.

``adaptive`` steps a base scheme (Jacobi or Gauss-Seidel, inputs approximated to ``order``, or
``implicit``: each attempt an implicit Newton step whose iteration, when it does not converge,
rejects the step and halves it) with a step size chosen from an error estimate:

- ``estimator="doubling"`` (Richardson): one step of h and two of h/2 from the same saved
  state; err = ‖y_h/2 − y_h‖ / (2^p − 1) with p = order + 1 the base scheme's order, in the
  norm ‖e‖ = max_i |e_i| / (atol + rtol·|y_i|) over every Real output; the two half steps are
  kept.
- ``estimator="defect"``: the free interface defect, the inputs' approximation at t + h
  against the coupled outputs actually produced there (one step per attempt; needs order >= 1,
  with order 0 it is the change of the inputs over the step).

A step with err <= 1 is accepted and the next is h·min(fac_max, max(fac_min, safety ·
err^(−0.7/k) · err_prev^(0.4/k))), a PI controller (Gustafsson 1991, in the form of Hairer &
Wanner, Solving ODEs II, IV.2), k = p for doubling, p + 1 for the defect. A rejected step — tolerance failed, or an FMU answered
fmi2Discard / fmi3Discard — is rolled back (FMU state) and retried smaller, down to ``h_min``,
below which the run ends with one clear line. Time events (an instance's next event, the
output times, the stop) are landed on exactly by the run loop's h_max. The steps taken and
rejected, and why, are in ``Result.algorithm`` and the sidecar.
"""
from __future__ import annotations

import math
from typing import Dict, List

from .algorithms import Algorithm, _check_order, feedthrough_instances, refresh, register
from .approximation import History, set_approximated_inputs, taylor_at
from .errors import ConfigError, FmiCallError, RunAborted, _t


@register
class Adaptive(Algorithm):
    """See the module's docstring."""
    name = "adaptive"
    options = {"base": "jacobi", "order": 1, "refresh": True, "estimator": "doubling", "rtol": 1e-6, "atol": 1e-9,
               "h_min": 1e-10, "h_max": None, "h0": None, "safety": 0.9, "fac_min": 0.2, "fac_max": 5.0}
    requires = ("can_get_and_set_state", "can_handle_variable_step")
    fixed_step = False

    def validate(self) -> None:
        o = self.opts
        problems = []
        if o["base"] not in ("jacobi", "gauss-seidel", "implicit"):
            problems.append(f"algorithm 'adaptive': option `base` must be jacobi, gauss-seidel or implicit, "
                            f"got {o['base']!r}")
        if o["estimator"] not in ("doubling", "defect"):
            problems.append(f"algorithm 'adaptive': option `estimator` must be doubling or defect, got {o['estimator']!r}")
        for k in ("rtol", "atol", "h_min", "safety", "fac_min", "fac_max"):
            v = o[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (v >= 0 if k == "atol" else v > 0):
                problems.append(f"algorithm 'adaptive': option `{k}` must be a positive number, got {v!r}")
        if not isinstance(o["refresh"], bool):
            problems.append(f"algorithm 'adaptive': option `refresh` must be true or false, got {o['refresh']!r}")
        for k in ("h_max", "h0"):
            v = o[k]
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0):
                problems.append(f"algorithm 'adaptive': option `{k}` must be a positive number or None, got {v!r}")
        if problems:
            raise ConfigError(problems)
        _check_order(self)

    def setup(self, system) -> None:
        super().setup(system)
        for inst in self.seq:
            inst.no_set_prior = 0
        o = self.opts
        self.order = int(o["order"])
        self.p = self.order + 1
        self.hist = History(self.seq, self.order + 1)
        self.h_max = float(o["h_max"] or (system.stop - system.start))
        self.h_next = float(o["h0"] or system.h)
        self.err_prev = 1.0
        self.counters = dict(accepted=0, rejected_tolerance=0, rejected_discard=0, rejected_iteration=0,
                             do_steps=0, h_smallest=math.inf, h_largest=0.0)
        self.rejections: List[Dict[str, object]] = []
        self.continuous = [[i for i, v in enumerate(getattr(inst, "outputs", None) or [None] * len(inst.values))
                            if getattr(v, "variability", "continuous") == "continuous"
                            and getattr(v, "type", "Real") in ("Real", "Float64", "Float32")]
                           for inst in self.seq]
        self.through = feedthrough_instances(self.seq) if o["refresh"] else []
        self.inner = None
        if o["base"] == "implicit":       # each attempt an implicit step (its loops iterated, Newton)
            from .coupling import Implicit
            self.inner = Implicit(method="newton", order=self.order)
            self.inner.setup(system)

    def initialize(self, t0: float) -> None:
        if self.inner is not None:
            self.inner.initialize(t0)
        self.hist.push(t0, self.seq)

    # -- one step of the base scheme
    def _base(self, t: float, h: float) -> None:
        seq = self.seq
        if self.inner is not None:
            before = self.inner.counters["do_steps"]
            self.inner.step(t, h)
            self.counters["do_steps"] += self.inner.counters["do_steps"] - before
            self.hist.push(t + h, seq)
            return
        gs = self.opts["base"] == "gauss-seidel"
        for pos, inst in enumerate(seq):
            set_approximated_inputs(inst, seq, self.hist, t, self.order, pos if gs else 0, h=h)
            if gs:
                inst.step(t, h)
                inst.read_outputs(t)
        if not gs:
            for inst in seq:
                inst.step(t, h)
            for inst in seq:
                inst.read_outputs(t)
        refresh(self.through, seq, t + h)     # feedthrough outputs consistent at t + h (Jacobi's refresh)
        self.counters["do_steps"] += len(seq)
        self.hist.push(t + h, seq)

    def _outputs(self) -> List[float]:
        """The continuous Real outputs (a discrete output, such as a counter, is not an error)."""
        out = []
        for inst, idx in zip(self.seq, self.continuous):
            vals = inst.values
            out.extend(vals[i] for i in idx)
        return out

    def _norm(self, e, y) -> float:
        rtol, atol = float(self.opts["rtol"]), float(self.opts["atol"])
        return max((abs(a) / (atol + rtol * abs(b)) for a, b in zip(e, y)), default=0.0)

    def _defect(self, t: float, h: float) -> float:
        """The inputs' polynomial at t + h (from the history before this step) against the
        coupled outputs at t + h."""
        k = len(self.hist.times) - 1          # points before the one just pushed
        q = min(self.order, k - 1)
        e, y = [], []
        for inst in self.seq:
            if not inst.fast_in:
                continue
            ts, ys = self.hist.inputs(inst, list(range(k - q - 1, k)))
            pred = taylor_at(ts, ys, t + h, 0)[0]
            got = inst.input_values(self.seq)
            e += [a - b for a, b in zip(pred, got)]
            y += got
        return self._norm(e, y)

    def _attempt(self, t: float, h: float, saved, snap) -> float:
        if self.opts["estimator"] == "defect":
            self._base(t, h)
            return self._defect(t, h)
        self._base(t, h)
        big = self._outputs()
        self._restore(t, saved, snap)
        self._base(t, h / 2)
        self._base(t + h / 2, h / 2)
        small = self._outputs()
        return self._norm([a - b for a, b in zip(small, big)], small) / (2.0 ** self.p - 1.0)

    def _restore(self, t, saved, snap) -> None:
        for inst in self.seq:
            inst.set_state(saved[inst.name], t)
            inst.read_outputs(t)
        self.hist.restore(snap[0])
        if self.inner is not None:
            self.inner.hist.restore(snap[1])

    def _snapshot(self):
        return self.hist.snapshot(), (self.inner.hist.snapshot() if self.inner is not None else None)

    def step(self, t: float, h_max: float) -> float:
        o = self.opts
        h = min(self.h_next, self.h_max, h_max)
        saved = {inst.name: inst.get_state(t) for inst in self.seq}
        snap = self._snapshot()
        try:
            while True:
                if h < float(o["h_min"]):
                    raise RunAborted(f"algorithm 'adaptive': the step fell to {h:.3g} s at t={_t(t)}, below "
                                     f"h_min = {float(o['h_min']):g} s ({self.rejections[-1]['why'] if self.rejections else ''})")
                try:
                    err = self._attempt(t, h, saved, snap)
                except FmiCallError as exc:
                    if not exc.discarded:
                        raise
                    self._reject(t, h, f"{exc.component} discarded the step", saved, snap, "rejected_discard")
                    h *= 0.5
                    continue
                except RunAborted as exc:        # the implicit base's iteration did not converge
                    if self.inner is None:
                        raise
                    self._reject(t, h, str(exc).split(" (iteration")[0], saved, snap, "rejected_iteration")
                    h *= 0.5
                    continue
                if not math.isfinite(err):
                    err = 1e10
                if err <= 1.0:
                    return self._accept(h, err)
                self._reject(t, h, f"error estimate {err:.3g} > 1", saved, snap, "rejected_tolerance")
                h *= max(float(o["fac_min"]), float(o["safety"]) * err ** (-1.0 / self._k()))
        finally:
            for inst in self.seq:
                try:
                    inst.free_state(saved[inst.name])
                except Exception:  # noqa: BLE001
                    pass

    def _k(self) -> float:
        return self.p if self.opts["estimator"] == "doubling" else self.p + 1

    def _accept(self, h: float, err: float) -> float:
        o = self.opts
        k = self._k()
        e = max(err, 1e-10)
        fac = float(o["safety"]) * e ** (-0.7 / k) * self.err_prev ** (0.4 / k)
        self.h_next = h * min(float(o["fac_max"]), max(float(o["fac_min"]), fac))
        self.err_prev = e
        c = self.counters
        c["accepted"] += 1
        c["h_smallest"] = min(c["h_smallest"], h)
        c["h_largest"] = max(c["h_largest"], h)
        return h

    def _reject(self, t, h, why, saved, snap, counter) -> None:
        self.counters[counter] += 1
        if len(self.rejections) < 1000:
            self.rejections.append({"t": t, "h": h, "why": why})
        self._restore(t, saved, snap)

    def stats(self) -> Dict[str, object]:
        out = dict(self.counters, base=self.opts["base"], order=self.order, estimator=self.opts["estimator"],
                   rejections=self.rejections[:100])
        if not math.isfinite(out["h_smallest"]):
            out["h_smallest"] = None
        return out
