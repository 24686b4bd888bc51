"""Input approximation: polynomials through the history of the coupling signals.

The inputs of an FMU over a communication step [t, t + h] are approximated by the
polynomial of degree p through the last p + 1 known values of their sources (Lagrange form):
extrapolated over the step when the sources are at t (Jacobi), interpolated when they already
reached t + h (Gauss-Seidel, and the iterations of implicit schemes). An FMU that declares
``canInterpolateInputs`` gets the polynomial as its value and derivatives at the step's start
(``fmi2SetRealInputDerivatives`` / ``fmi3SetInputDerivatives``, orders 1..p); any other FMU
gets a value held over the step. Where the history is shorter than p + 1 points (the first
steps) the degree drops to what there is: degree min(p, k) at step k (so order 0 at the first
step), which keeps the error of the first steps at the order they have; the run's global
order is p + 1 from the third step on (Kübler & Schiehlen 2000; Arnold & Günther 2001).
"""
from __future__ import annotations

from typing import List, Sequence, Tuple


def taylor_at(ts: Sequence[float], ys: Sequence[Sequence[float]], t0: float,
              order: int) -> List[List[float]]:
    """Value and derivatives 1..order at ``t0`` of the interpolating polynomial through
    (ts[i], ys[i]) (ys[i] a vector; ``len(ts) - 1`` is the degree, at most 2 here).

    Returns [value, d1, d2][:order + 1] as lists over the vector's components."""
    n = len(ts)
    m = len(ys[0]) if ys else 0
    out = [[0.0] * m for _ in range(order + 1)]
    # Lagrange basis l_i(t) and its first two derivatives at t0
    for i in range(n):
        others = [ts[j] for j in range(n) if j != i]
        den = 1.0
        for tj in others:
            den *= ts[i] - tj
        a = [t0 - tj for tj in others]
        if n == 1:
            l0, l1, l2 = 1.0, 0.0, 0.0
        elif n == 2:
            l0, l1, l2 = a[0] / den, 1.0 / den, 0.0
        else:
            l0, l1, l2 = a[0] * a[1] / den, (a[0] + a[1]) / den, 2.0 / den
        basis = (l0, l1, l2)
        yi = ys[i]
        for d in range(order + 1):
            b = basis[d]
            if b:
                row = out[d]
                for c in range(m):
                    row[c] += b * yi[c]
    return out


class History:
    """The last ``depth`` (time, values) pairs of every instance's outputs."""

    def __init__(self, seq, depth: int):
        self.depth = max(1, depth)
        self.times: List[float] = []
        self.values: List[List[list]] = []      # [point][instance] -> outputs

    def push(self, t: float, seq) -> None:
        self.times.append(t)
        self.values.append([list(i.values) for i in seq])
        if len(self.times) > self.depth:
            del self.times[0], self.values[0]

    def replace_last(self, t: float, seq) -> None:
        self.times[-1] = t
        self.values[-1] = [list(i.values) for i in seq]

    def inputs(self, inst, points: Sequence[int]) -> Tuple[List[float], List[List[float]]]:
        """(times, the instance's Real inputs at each of the history points ``points``)."""
        ts = [self.times[p] for p in points]
        ys = [[f * self.values[p][si][so] + o for si, so, f, o in inst.inputs] for p in points]
        return ts, ys

    def snapshot(self):
        return list(self.times), [list(v) for v in self.values]

    def restore(self, snap) -> None:
        self.times, self.values = list(snap[0]), [list(v) for v in snap[1]]


def set_approximated_inputs(inst, seq, hist: "History", t: float, order: int, pos: int,
                            end: "Sequence[float] | None" = None, h: float = 0.0) -> None:
    """Set ``inst``'s Real inputs for the step from t: the polynomial of degree <= ``order``
    through the history (and, for sources already stepped — position < ``pos`` in ``seq`` —
    their current values at t + h; or, with ``end``, the iterate ``end`` at t + h), as value
    and derivatives at t for an FMU that interpolates inputs, else the latest value (or
    ``end``) held over the step."""
    caps = inst.capabilities
    interp = order > 0 and caps is not None and caps.can_interpolate_inputs
    if not inst.fast_in:
        inst.set_inputs(seq, t)
        return
    if not interp:
        if end is not None:
            inst.set_real_inputs(end, t)
        else:
            inst.set_inputs(seq, t)
        return
    k = len(hist.times)
    q = min(order, k - 1 + (1 if end is not None else 0))
    if end is not None:
        pts = list(range(k - q, k)) if q else []
        ts, ys = hist.inputs(inst, pts)
        ts, ys = ts + [t + h], ys + [list(end)]
        if q == 0:            # a single point: the value at the end, held
            inst.set_real_inputs(end, t)
            return
        # the polynomial's value and derivatives at t: through the points ..., t, t + h
        d = taylor_at(ts[-(q + 1):], ys[-(q + 1):], t, q)
    else:
        cols = []
        for j, (si, so, f, o) in enumerate(inst.inputs):
            fresh = si < pos
            qj = min(order, k - (0 if fresh else 1))
            pts = list(range(k - (qj if fresh else qj + 1), k))
            tj = [hist.times[p] for p in pts]
            yj = [[f * hist.values[p][si][so] + o] for p in pts]
            if fresh:
                tj, yj = tj + [t + h], yj + [[f * seq[si].values[so] + o]]
            if qj == 0:
                cols.append([yj[0][0] if not fresh else f * hist.values[-1][si][so] + o] + [0.0] * order)
                continue
            dj = taylor_at(tj, yj, t, qj)
            cols.append([row[0] for row in dj] + [0.0] * (order - qj))
        d = [[c[i] for c in cols] for i in range(order + 1)]
        q = order
    inst.set_real_inputs(d[0], t)
    for i in range(1, q + 1):
        inst.set_input_derivatives(i, d[i], t)


def output_derivatives(seq, order: int, t: float):
    """For every instance of ``seq`` that declares ``maxOutputDerivativeOrder`` >= 1 and has Real
    outputs on the fast path: its outputs' derivatives 1..min(order, max) at t (fmi2GetReal-
    OutputDerivatives / fmi3GetOutputDerivatives), else None. An output with direct
    feedthrough changes with the inputs: such an FMU first gets its inputs' derivatives from
    its sources' (the chain rule), so its own are asked for after theirs."""
    n = len(seq)
    ders: list = [None] * n
    done: set = set()
    for _ in range(n + 1):
        for i, inst in enumerate(seq):
            if i in done:
                continue
            caps = getattr(inst, "capabilities", None)
            q = min(order, caps.max_output_derivative_order) if caps is not None else 0
            if q < 1 or not inst.fast_out:
                done.add(i)
                continue
            model = getattr(inst, "model", None)
            feed = inst.fast_in and model is not None and any(model.feedthrough.values()) and caps.can_interpolate_inputs
            if feed:
                if any(si not in done for si, so, f, o in inst.inputs):
                    continue
                for d in range(1, q + 1):
                    inst.set_input_derivatives(d, [f * ders[si][d - 1][so] if ders[si] is not None and d <= len(ders[si])
                                                   else 0.0 for si, so, f, o in inst.inputs], t)
            ders[i] = [inst.get_output_derivatives(d, t) for d in range(1, q + 1)]
            done.add(i)
    return ders


def set_hermite_inputs(inst, seq, ders, hist: "History", t: float, order: int) -> None:
    """Jacobi with the sources' own output derivatives (Hermite data) instead of the history:
    an FMU that interpolates inputs gets its inputs' value and derivatives 1..order at t, each
    derivative ``factor * d^k y_source`` where the source gives it, else from the history's
    polynomial (cosim.approximation.taylor_at); other FMUs get the value at t."""
    caps = inst.capabilities
    if not inst.fast_in or order < 1 or caps is None or not caps.can_interpolate_inputs:
        inst.set_inputs(seq, t)
        return
    k = len(hist.times)
    q = min(order, k - 1)
    fallback = taylor_at(*hist.inputs(inst, list(range(k - q - 1, k))), t, q) if q > 0 else None
    values = inst.input_values(seq)
    inst.set_real_inputs(values, t)
    for d in range(1, order + 1):
        row = []
        for j, (si, so, f, o) in enumerate(inst.inputs):
            src = ders[si]
            if src is not None and d <= len(src):
                row.append(f * src[d - 1][so])
            elif fallback is not None and d <= q:
                row.append(fallback[d][j])
            else:
                row.append(0.0)
        inst.set_input_derivatives(d, row, t)
