"""Implicit coupling: within each communication step, the coupling inputs are iterated to
a fixed point with rollback (FMU state), so that every FMU's inputs over [t, t + h] agree with
the outputs its sources produce. Algebraic loops between direct-feedthrough outputs are
solved by the same iteration, at every communication point and at initialization.

With u the vector of every connected Real input at t + h and g(u) what the outputs
produce after all FMUs stepped from their saved states at t with inputs u (interpolated
through the history for FMUs that interpolate inputs, else held at u over the step), the
step solves r(u) = g(u) − u = 0 by

- ``fixed-point``: u ← g(u) (Gauss–Jacobi waveform iteration; converges where the loop's
  gain is below 1);
- ``aitken``: u ← u + ω r with Aitken's dynamic relaxation ω (Küttler & Wall 2008);
- ``iqn-ils``: interface quasi-Newton with an inverse Jacobian from least squares over the
  iteration's differences (Degroote, Bathe & Vierendeels 2009);
- ``newton``: u ← u − J⁻¹ r with J = ∂g/∂u − I by forward differences (one rollback and step
  per input), reused across steps while the iteration contracts fast enough. With
  ``jacobian="directional"`` ∂g/∂u is assembled instead from the FMUs' directional derivatives
  of their outputs with respect to their inputs (every FMU of the loop must provide them), by
  the chain rule along the sweep, at the point of the last evaluation: no extra step. That is
  the feedthrough part of ∂g/∂u: exact at initialization and wherever the outputs at t + h
  depend on the inputs at t + h only directly; it leaves out how the inputs held over the step
  move the states (O(h)), so during steps Newton becomes a chord iteration (docs/interop.md).

Converged when ‖r‖∞ ≤ tol · (1 + ‖u‖∞). Divergence (a non-finite or growing residual) or
no convergence within ``max_iter`` ends the run with one line naming the loop's signals, the
time and the residual (status 'failed', exit 1); the rows so far are kept.
"""
from __future__ import annotations

import math
from typing import Dict, List

from .algorithms import Algorithm, _check_order, register
from .approximation import History, set_approximated_inputs, taylor_at
from .errors import ConfigError, RunAborted, _t

METHODS = ("fixed-point", "aitken", "iqn-ils", "newton")


def _norm(v) -> float:
    return max((abs(x) for x in v), default=0.0)


@register
class Implicit(Algorithm):
    """Implicit (iterative) coupling with rollback; see the module's docstring."""
    name = "implicit"
    options = {"method": "newton", "tol": 1e-10, "max_iter": 30, "order": 0, "jacobian_reuse": True,
               "relaxation": 0.5, "sweep": "gauss-seidel", "jacobian": "differences"}
    requires = ("can_get_and_set_state",)
    solves_loops = True

    def validate(self) -> None:
        o = self.opts
        problems = []
        if o["method"] not in METHODS:
            problems.append(f"algorithm 'implicit': option `method` must be one of {', '.join(METHODS)}, "
                            f"got {o['method']!r}")
        if isinstance(o["tol"], bool) or not isinstance(o["tol"], (int, float)) or not o["tol"] > 0:
            problems.append(f"algorithm 'implicit': option `tol` must be a positive number, got {o['tol']!r}")
        if isinstance(o["max_iter"], bool) or not isinstance(o["max_iter"], int) or o["max_iter"] < 1:
            problems.append(f"algorithm 'implicit': option `max_iter` must be an integer >= 1, got {o['max_iter']!r}")
        r = o["relaxation"]
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not 0 < r <= 1:
            problems.append(f"algorithm 'implicit': option `relaxation` must be in (0, 1], got {r!r}")
        if o["sweep"] not in ("gauss-seidel", "jacobi"):
            problems.append(f"algorithm 'implicit': option `sweep` must be gauss-seidel or jacobi, got {o['sweep']!r}")
        if o["jacobian"] not in ("differences", "directional"):
            problems.append(f"algorithm 'implicit': option `jacobian` must be differences or directional, "
                            f"got {o['jacobian']!r}")
        elif o["jacobian"] == "directional" and o["method"] != "newton":
            problems.append("algorithm 'implicit': option `jacobian` is for method newton, "
                            f"got method {o['method']!r}")
        if problems:
            raise ConfigError(problems)
        _check_order(self)

    def setup(self, system) -> None:
        super().setup(system)
        from .graph import strongly_connected
        seq = self.seq
        self.order = int(self.opts["order"])
        self.hist = History(seq, self.order + 1)
        for inst in seq:
            inst.no_set_prior = 0
            if inst.setters:
                raise ConfigError([f"algorithm 'implicit': component {inst.name!r} has inputs that are not "
                                   "Real (Float64); only Real couplings can be iterated"])
        # the FMUs' connection graph, condensed: groups in upstream-first order; a group on a
        # cycle (or an FMU feeding itself) is iterated, any other is stepped once
        pos = {inst.name: k for k, inst in enumerate(seq)}
        edges = {inst.name: [] for inst in seq}
        for inst in seq:
            for si, so, f, o in inst.inputs:
                edges[seq[si].name].append(inst.name)
        self.groups = []
        for comp in reversed(strongly_connected(edges)):
            members = sorted((seq[pos[n]] for n in comp), key=lambda i: pos[i.name])
            names = set(comp)
            cyclic = len(comp) > 1 or comp[0] in edges[comp[0]]
            internal = []             # per member: (input index, u index) of inputs fed inside the group
            labels = []
            k = 0
            for inst in members:
                own = []
                for j, (si, so, f, o) in enumerate(inst.inputs):
                    if cyclic and seq[si].name in names:
                        own.append((j, k))
                        labels.append(f"{inst.name}.{inst.input_names[j]}")
                        k += 1
                internal.append(own)
            order = {i.name: n for n, i in enumerate(members)}
            fresh = [{j for j, (si, so, f, o) in enumerate(inst.inputs)
                      if seq[si].name in order and order[seq[si].name] < order[inst.name]} for inst in members]
            self.groups.append(dict(members=members, cyclic=cyclic, internal=internal, n=k, labels=labels,
                                    J=None, J_key=None, fresh=fresh))
        self.n = sum(g["n"] for g in self.groups)
        if self.opts["jacobian"] == "directional":
            lacking = [i.name for g in self.groups if g["cyclic"] for i in g["members"]
                       if not (i.capabilities and i.capabilities.provides_directional_derivatives)]
            if lacking:
                raise ConfigError([f"algorithm 'implicit': option jacobian=directional needs directional derivatives "
                                   f"from every FMU of a loop; {', '.join(lacking)} do(es) not provide them "
                                   "(providesDirectionalDerivative)"])
        self.system_instances = {inst.name: inst for inst in seq}
        self.counters = dict(steps=0, iterations=0, max_iterations=0, evaluations=0, do_steps=0,
                             jacobians=0, directional_calls=0, loops=[[i.name for i in g["members"]] for g in self.groups if g["cyclic"]])

    # -- the map g on one group
    def _g(self, grp) -> List[float]:
        out: List[float] = [0.0] * grp["n"]
        for inst, own in zip(grp["members"], grp["internal"]):
            if own:
                vals = inst.input_values(self.seq)
                for j, k in own:
                    out[k] = vals[j]
        return out

    def _inputs(self, inst, own, u) -> List[float]:
        vals = inst.input_values(self.seq)
        for j, k in own:
            vals[j] = u[k]
        return vals

    def _set(self, inst, u_i, t, h, stepping: bool) -> None:
        """The iterate as the inputs over the step: interpolated between the history and u_i at
        t + h for an FMU that interpolates inputs (cosim.approximation), else u_i held."""
        if inst.fast_in:
            set_approximated_inputs(inst, self.seq, self.hist, t, self.order if stepping else 0, 0,
                                    end=list(u_i), h=h)

    def _evaluate(self, grp, u, t, h, saved) -> List[float]:
        """g(u) on a group: restore (when ``saved``), set the inputs, step (when h), read.

        ``sweep="gauss-seidel"``: the members step one after another and an input fed by a
        member that already stepped in this sweep takes that member's new output (the iterate
        u only for the others); ``"jacobi"``: every member steps with the iterate."""
        c = self.counters
        c["evaluations"] += 1
        members = grp["members"]
        if h > 0 and self.opts["sweep"] == "gauss-seidel":
            for inst, own, fresh in zip(members, grp["internal"], grp["fresh"]):
                if saved is not None:
                    inst.set_state(saved[inst.name], t)
                vals = inst.input_values(self.seq)
                for j, k in own:
                    if j not in fresh:
                        vals[j] = u[k]
                self._set(inst, vals, t, h, True)
                inst.step(t, h)
                inst.read_outputs(t)
            c["do_steps"] += len(members)
            return self._g(grp)
        for inst, own in zip(members, grp["internal"]):
            if saved is not None:
                inst.set_state(saved[inst.name], t)
            self._set(inst, self._inputs(inst, own, u), t, h, h > 0)
        if h > 0:
            for inst in members:
                inst.step(t, h)
            c["do_steps"] += len(members)
        for inst in members:
            inst.read_outputs(t)
        return self._g(grp)

    # -- the solve
    def _jacobian(self, grp, u, g0, t, h, saved):
        import numpy as np
        n = grp["n"]
        J = np.empty((n, n))
        for j in range(n):
            e = 1e-7 * max(1.0, abs(u[j]))
            up = list(u)
            up[j] += e
            gj = self._evaluate(grp, up, t, h, saved)
            J[:, j] = (np.asarray(gj) - np.asarray(g0)) / e
        self.counters["jacobians"] += 1
        return J - np.eye(n)

    def _jacobian_directional(self, grp, t, h):
        """∂g/∂u − I from the members' directional derivatives at their current point, by the
        chain rule along the sweep (an input fed by a member stepped before it in a Gauss–Seidel
        sweep carries that member's derivatives; an input fed from the iterate, a unit row)."""
        import numpy as np
        n, seq = grp["n"], self.seq
        jacobi = self.opts["sweep"] == "jacobi" or h == 0      # at h = 0 every member takes the iterate
        pos = {inst.name: m for m, inst in enumerate(grp["members"])}
        dY: Dict = {}      # (member, output index) -> d y / d u (a row of n)
        for m, (inst, own, fresh) in enumerate(zip(grp["members"], grp["internal"], grp["fresh"])):
            T = np.zeros((inst.n_in, n))
            for j, k in own:
                si, so, f, o = inst.inputs[j]
                if j in fresh and not jacobi:
                    T[j] = f * dY[(pos[seq[si].name], so)]
                else:
                    T[j, k] = 1.0
            wanted = sorted({so for i2 in grp["members"] for si, so, f, o in i2.inputs
                             if seq[si] is inst})
            cols = [j for j in range(inst.n_in) if T[j].any()]
            D = np.zeros((len(wanted), inst.n_in))
            for j in cols:
                D[:, j] = inst.directional_derivative(wanted, [j], [1.0], t=t)
                self.counters["directional_calls"] += 1
            rows = D @ T
            for a, so in enumerate(wanted):
                dY[(m, so)] = rows[a]
        J = np.zeros((n, n))
        for inst, own in zip(grp["members"], grp["internal"]):
            for j, k in own:
                si, so, f, o = inst.inputs[j]
                J[k] = f * dY[(pos[seq[si].name], so)]
        self.counters["jacobians"] += 1
        return J - np.eye(n)

    def _solve(self, grp, u, t: float, h: float, saved) -> List[float]:
        import numpy as np
        o = self.opts
        tol, method = float(o["tol"]), o["method"]
        g = self._evaluate(grp, u, t, h, saved if h > 0 else None)
        r = [a - b for a, b in zip(g, u)]
        r0 = _norm(r)
        omega = float(o["relaxation"])
        V: List = []
        W: List = []
        prev = None
        fresh_j = False
        norms: List[float] = []
        for it in range(1, int(o["max_iter"]) + 1):
            nr = _norm(r)
            norms.append(nr)
            # diverging: not finite, far above the start, or growing over the last six iterations
            # (compared two apart: a loop's residual may alternate between its signals)
            growing = len(norms) > 6 and norms[-1] > norms[-3] > norms[-5] > norms[-7]
            if not math.isfinite(nr) or (it > 3 and nr > 1e3 * max(r0, tol)) or growing:
                self._diverged(grp, t, r, it, "diverges")
            if nr <= tol * (1.0 + _norm(u)):
                self._count(it)
                return u
            if method == "fixed-point":
                u = list(g)
            elif method == "aitken":
                if prev is not None:
                    dr = [a - b for a, b in zip(r, prev)]
                    den = sum(x * x for x in dr)
                    if den > 0:
                        omega = -omega * sum(a * b for a, b in zip(prev, dr)) / den
                u = [a + omega * b for a, b in zip(u, r)]
            elif method == "iqn-ils":
                if prev is not None:
                    V.insert(0, [a - b for a, b in zip(r, prev[0])])
                    W.insert(0, [a - b for a, b in zip(g, prev[1])])
                if V:
                    Vm = np.array(V).T
                    alpha = np.linalg.lstsq(Vm, -np.asarray(r), rcond=None)[0]
                    u = list(np.asarray(g) + np.array(W).T @ alpha)
                else:
                    u = [a + omega * b for a, b in zip(u, r)]
            else:  # newton
                # the Jacobian is reused across steps while the map keeps its form (the inputs'
                # polynomial degree grows over the first steps) and the iteration contracts
                key = (min(self.order, len(self.hist.times)), h)
                if grp["J"] is None or not o["jacobian_reuse"] or grp["J_key"] != key or \
                        (prev is not None and nr > 0.5 * _norm(prev) and not fresh_j):
                    grp["J_key"] = key
                    grp["J"] = self._jacobian_directional(grp, t + h, h) if o["jacobian"] == "directional" \
                        else self._jacobian(grp, u, g, t, h, saved)
                    fresh_j = True
                du = np.linalg.solve(grp["J"], -np.asarray(r))
                u = list(np.asarray(u) + du)
            prev = r if method != "iqn-ils" else (r, g)
            g = self._evaluate(grp, u, t, h, saved if h > 0 else None)
            r = [a - b for a, b in zip(g, u)]
        if _norm(r) <= tol * (1.0 + _norm(u)):
            self._count(int(o["max_iter"]))
            return u
        self._diverged(grp, t, r, int(o["max_iter"]), f"did not converge in {o['max_iter']} iterations")

    def _count(self, it: int) -> None:
        c = self.counters
        c["iterations"] += it
        c["max_iterations"] = max(c["max_iterations"], it)

    def _diverged(self, grp, t, r, it, how) -> None:
        worst = sorted(range(len(r)), key=lambda i: -abs(r[i]) if math.isfinite(r[i]) else -math.inf)[:3]
        loop = ", ".join(i.name for i in grp["members"])
        raise RunAborted(f"algorithm 'implicit' ({self.opts['method']}): the coupling iteration {how} at "
                         f"t={_t(t)} in the loop of {loop} (iteration {it}; largest residuals "
                         + ", ".join(f"{grp['labels'][i]} {r[i]:.3g}" for i in worst) + ")")

    # -- the contract
    def initialize(self, t0: float) -> None:
        for grp in self.groups:
            if grp["cyclic"] and grp["n"]:
                u = self._solve(grp, self._g(grp), t0, 0.0, None)
                self._evaluate(grp, u, t0, 0.0, None)
        self.hist.push(t0, self.seq)

    def _predict(self, grp, t: float, h: float) -> List[float]:
        """The iteration's start: the inputs extrapolated to t + h from the history (order >= 1),
        else their values now."""
        k = len(self.hist.times)
        if not (self.order and k >= 2):
            return self._g(grp)
        q = min(self.order, k - 1)
        u = [0.0] * grp["n"]
        for inst, own in zip(grp["members"], grp["internal"]):
            if own:
                ts, ys = self.hist.inputs(inst, list(range(k - q - 1, k)))
                d = taylor_at(ts, ys, t + h, 0)[0]
                for j, kk in own:
                    u[kk] = d[j]
        return u

    def step(self, t: float, h: float) -> float:
        seq = self.seq
        saved = {inst.name: inst.get_state(t) for grp in self.groups if grp["cyclic"] for inst in grp["members"]}
        try:
            for grp in self.groups:
                if not grp["cyclic"] or not grp["n"]:
                    for inst in grp["members"]:        # upstream of every loop: stepped once
                        inst.set_inputs(seq, t)
                        inst.step(t, h)
                        inst.read_outputs(t)
                    self.counters["do_steps"] += len(grp["members"])
                    continue
                self._solve(grp, self._predict(grp, t, h), t, h, saved)
                # the group is at t + h, stepped with the solution; its inputs at t + h from the outputs
                for inst, own in zip(grp["members"], grp["internal"]):
                    if inst.fast_in:
                        inst.set_real_inputs(inst.input_values(seq), t + h)
                for inst in grp["members"]:
                    inst.read_outputs(t + h)
        finally:
            for name, s in saved.items():
                try:
                    self.system_instances[name].free_state(s)
                except Exception:  # noqa: BLE001 - freeing on the way out
                    pass
        self.hist.push(t + h, seq)
        self.counters["steps"] += 1
        return h

    def stats(self) -> Dict[str, object]:
        return dict(self.counters, method=self.opts["method"], order=self.order)
