"""The connections inside a Model Exchange group (cosim.modelexchange): each one
u_dst := factor * y_src + offset, put in dependency order from the members' declared output
dependencies, and the algebraic loops among them solved (fixed point, then Newton's method);
and the values that come from outside the group (inputs no connection drives) or are read.
Mixed into :class:`cosim.modelexchange.MEGroup`, whose ``links``, ``members``, ``counts``,
``rtol`` and ``time`` it uses."""
from __future__ import annotations

from typing import Any, Dict, List, Tuple

import numpy as np

from .errors import CosimError
from .graph import strongly_connected
from .me_fmi import REAL_TYPES, Member, output_dependencies

LOOP_MAX_ITERATIONS = 30


class Link:
    """A connection u_dst := factor · y_src + offset."""

    def __init__(self, src: Member, sv, dst: Member, dv, factor: float, offset: float):
        self.src, self.sv, self.dst, self.dv = src, sv, dst, dv
        self.factor, self.offset = float(factor), float(offset)
        self.real = sv.type in REAL_TYPES and dv.type in REAL_TYPES
        self.value: Any = None              # last value set on dst
        self.label = f"{src.name}.{sv.name} -> {dst.name}.{dv.name}"

    def source(self):
        y = self.src.get(self.sv)
        if self.real:
            return self.factor * y + self.offset
        if self.factor != 1.0 or self.offset != 0.0:
            return type(y)(self.factor * y + self.offset) if not isinstance(y, (bool, str)) else y
        return y

    def push(self, value) -> bool:
        """Set ``value`` on the destination; True if it differs from the last one set."""
        changed = self.value is None or value != self.value
        self.dst.set(self.dv, value)
        self.value = value
        return changed


class Connections:
    """The group's connections: their order and their solution (see the module's docstring)."""

    def _plan(self) -> List[Tuple[List[Link], bool]]:
        """Order the connections so that each is evaluated after every connection whose
        destination its source depends on (direct feedthrough, from the outputs'
        ``dependencies``; undeclared: on every input). Strongly connected sets of two or more
        connections (or one feeding itself) are algebraic loops, solved together."""
        deps = {m.name: output_dependencies(m.md) for m in self.members}
        n = len(self.links)
        succ: List[List[int]] = [[] for _ in range(n)]
        for a, la in enumerate(self.links):
            for b, lb in enumerate(self.links):
                if la.dst is not lb.src:
                    continue
                d = deps[lb.src.name].get(lb.sv.name, [])
                # a state or local read as a "source" depends on no input
                if lb.sv.causality != "output":
                    d = []
                if d is None or la.dv.name in d:
                    succ[a].append(b)
        stages = []
        # the links' strongly connected components, in topological order (cosim.graph's Tarjan
        # gives them sinks first)
        for comp in reversed(strongly_connected({i: succ[i] for i in range(n)})):
            loop = len(comp) > 1 or comp[0] in succ[comp[0]]
            stages.append(([self.links[i] for i in sorted(comp)], loop))
        return stages

    def _resolve(self) -> bool:
        """Push every connection in dependency order; True if some destination changed."""
        changed = False
        for links, loop in self.stages:
            if loop:
                changed |= self._solve_loop(links)
            else:
                ln = links[0]
                changed |= ln.push(ln.source())
        return changed

    def _solve_loop(self, links: List[Link]) -> bool:
        """Solve u = g(u), g(u)_i = factor_i · y_src_i(u) + offset_i, for the destinations u of
        an algebraic loop: fixed point first (it is exact at once when the loop is not a real
        one), then Newton's method with a forward-difference Jacobian (Kelley, "Solving
        Nonlinear Equations with Newton's Method", SIAM 2003, §1.2, §2.3)."""
        self.counts["loop_solves"] += 1
        if not all(ln.real for ln in links):        # discrete loop: fixed point only
            for _ in range(LOOP_MAX_ITERATIONS):
                if not any([ln.push(ln.source()) for ln in links]):
                    return False
            raise CosimError(f"algebraic loop {', '.join(ln.label for ln in links)} at "
                             f"t={self.time!r}: the discrete values did not settle in "
                             f"{LOOP_MAX_ITERATIONS} iterations")
        old = [ln.value for ln in links]
        u = np.array([0.0 if v is None else float(v) for v in old])

        def g(u):
            for ln, ui in zip(links, u):
                ln.dst.set(ln.dv, float(ui))
                ln.value = float(ui)
            return np.array([ln.source() for ln in links])

        tol = 1e-3 * self.rtol
        gu = g(u)
        r = gu - u
        it = 0
        for it in range(1, LOOP_MAX_ITERATIONS + 1):
            scale = tol * (1.0 + np.abs(u))
            if np.all(np.abs(r) <= scale):
                break
            # the residual after a plain substitution tells whether the loop is real
            u1 = gu
            g1 = g(u1)
            r1 = g1 - u1
            if np.all(np.abs(r1) <= tol * (1.0 + np.abs(u1))):
                u, gu, r = u1, g1, r1
                break
            n = len(u1)
            J = np.empty((n, n))
            for j in range(n):
                du = 1e-7 * max(1.0, abs(u1[j]))
                up = u1.copy()
                up[j] += du
                J[:, j] = (g(up) - g1) / du
            J -= np.eye(n)
            try:
                step = np.linalg.solve(J, -r1)
            except np.linalg.LinAlgError:
                raise CosimError(f"algebraic loop {', '.join(ln.label for ln in links)} at "
                                 f"t={self.time!r}: singular Jacobian (I - dg/du)") from None
            u = u1 + step
            gu = g(u)
            r = gu - u
        else:
            raise CosimError(f"algebraic loop {', '.join(ln.label for ln in links)} at "
                             f"t={self.time!r}: Newton did not converge in "
                             f"{LOOP_MAX_ITERATIONS} iterations (residual "
                             f"{float(np.max(np.abs(r))):.3g})")
        self.counts["loop_iterations"] += it
        # leave the FMUs at the solution
        for ln, ui in zip(links, u):
            ln.dst.set(ln.dv, float(ui))
            ln.value = float(ui)
        return any(o is None or abs(float(o) - float(ui)) > 0 for o, ui in zip(old, u))

    # -- values -------------------------------------------------------------------------------
    def set_input(self, member: str, var: str, value):
        """Set an input driven from outside the group, held constant over the next steps. A
        change of a continuous Real input restarts CVODE (the right-hand side jumps); a
        discrete input is applied in an event iteration at the start of the next step, as FMI
        allows discrete inputs to change only in Event Mode."""
        m = self.member(member)
        v = m.variable(var)
        if v.causality != "input":
            raise CosimError(f"{member}.{var}: not an input (causality {v.causality})")
        if any(ln.dst is m and ln.dv is v for ln in self.links):
            raise CosimError(f"{member}.{var}: driven by a connection inside the group")
        if v.type in REAL_TYPES and v.variability == "continuous":
            if self.cvode is not None and m.get(v) != value:
                self._reinit = True
            m.set(v, value)
        elif self.cvode is None:
            m.set(v, value)
        else:
            self._pending.append((m, v, value))

    def get(self, member: str, var: str):
        m = self.member(member)
        return m.get(m.variable(var))

    def outputs(self, member: str) -> Dict[str, Any]:
        m = self.member(member)
        return {v.name: m.get(v) for v in m.md.modelVariables if v.causality == "output"}
