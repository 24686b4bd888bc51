"""Co-simulation algorithms: the contract between the run driver and an algorithm, and
the fixed-step schemes (Gauss-Seidel, Jacobi).

The contract (in the spirit of libcosim's ``algorithm`` and scipy's ``OdeSolver``):

1. **Name and options.** ``name`` is the registry key (``--algorithm NAME``, ``simulate(...,
   algorithm=NAME)``); ``options`` maps each option to its default. ``Algorithm(**options)``
   validates them: an unknown option or a bad value is a ConfigError naming it.
2. **Requirements.** ``requires`` lists the :class:`cosim.checking.Capabilities` fields that
   every FMU must have (e.g. ``can_get_and_set_state`` to roll back). ``check(models)``
   returns one line per FMU and missing capability; ``check_system`` (and so ``cosim check``
   and ``cosim run``) refuses the system with them before anything is instantiated.
3. **setup(system)** is called once, after the instances exist and are wired, before
   initialization. ``system`` gives ``seq`` (the instances in stepping order), ``start``,
   ``stop``, ``h`` (the nominal communication step) and ``checked`` (the CheckedSystem:
   connections, loops). An algorithm that may roll back sets ``inst.no_set_prior = 0``.
4. **initialize(t0)** is called once, after every FMU left initialization mode with
   consistent outputs at t0 (their ``values``).
5. **step(t, h_max) -> h_taken** advances every instance from t to t + h_taken, with
   0 < h_taken <= h_max, and leaves each instance's ``values`` at its outputs at
   t + h_taken. A ``fixed_step`` algorithm always takes h_max, which the driver sets to the
   nominal step on the grid t_k = start + k*h (t passed exactly as start + k*h). A
   variable-step algorithm is given h_max up to the next communication point, time event or
   the stop time; it may take less (retrying internally after a rollback). A failing FMI
   call raises :class:`FmiCallError`; an FMU asking to end the run raises ``TerminationRequest``.
6. **stats()** returns the counters that go into the sidecar under ``algorithm``: steps
   taken, rejected (and why), iterations, doStep calls.
"""
from __future__ import annotations

from typing import Dict, List, Mapping, Sequence, Type

from .errors import ConfigError


class Algorithm:
    """Base of every co-simulation algorithm; see the module's docstring for the contract."""
    name = ""
    options: Mapping[str, object] = {}
    requires: Sequence[str] = ()
    fixed_step = True
    solves_loops = False          # algebraic loops are iterated, not broken by the order
    system = None                 # set by setup

    def __init__(self, **options):
        unknown = sorted(set(options) - set(self.options))
        if unknown:
            known = ", ".join(self.options) or "none"
            raise ConfigError([f"algorithm {self.name!r} has no option {u!r} (its options: {known})"
                               for u in unknown])
        self.opts: Dict[str, object] = {**self.options, **options}
        self.validate()
        self.steps = 0

    def validate(self) -> None:
        """Check ``self.opts``; raise ConfigError naming the option and what was expected."""

    def check(self, models: Mapping[str, object]) -> List[str]:
        """One line per FMU and capability this algorithm requires and the FMU lacks."""
        from .checking import Capabilities
        out = []
        for name, m in models.items():
            caps = getattr(m, "capabilities", None) or Capabilities()
            for req in self.requires:
                if not getattr(caps, req):
                    attr = Capabilities.ATTRIBUTES.get(req, req)
                    out.append(f"component {name!r} ({m.spec.source}): {attr} is false, which "
                               f"algorithm {self.name!r} needs")
        return out

    def setup(self, system) -> None:
        self.system = system
        self.seq = system.seq

    def initialize(self, t0: float) -> None:
        pass

    def step(self, t: float, h_max: float) -> float:
        raise NotImplementedError

    def stats(self) -> Dict[str, object]:
        return {"steps": self.steps}


ALGORITHMS: Dict[str, Type[Algorithm]] = {}


def register(cls: Type[Algorithm]) -> Type[Algorithm]:
    """Class decorator: make ``cls`` available by its ``name``."""
    ALGORITHMS[cls.name] = cls
    return cls


def make(name: str, options: Mapping[str, object] = None) -> Algorithm:
    """An algorithm by name, with options; a ConfigError names an unknown one."""
    cls = ALGORITHMS.get(name)
    if cls is None:
        raise ConfigError([f"`algorithm` must be one of {', '.join(ALGORITHMS)}, got {name!r}"])
    return cls(**dict(options or {}))


def feedthrough_instances(seq) -> list:
    """The instances with a declared direct feedthrough (an output that depends on an input)."""
    return [i for i in seq if getattr(i, "model", None) is not None and any(i.model.feedthrough.values())]


def refresh(through, seq, t: float, passes=None) -> None:
    """Make outputs with direct feedthrough consistent at t: their inputs set from the current
    outputs and their outputs read again, as many passes as there are such instances (or
    ``passes``)."""
    for _ in range(len(through) if passes is None else passes):
        for inst in through:
            inst.set_inputs(seq, t)
            inst.read_outputs(t)


def _check_order(alg) -> None:
    o = alg.opts.get("order")
    if isinstance(o, bool) or not isinstance(o, int) or o not in (0, 1, 2):
        raise ConfigError([f"algorithm {alg.name!r}: option `order` (input approximation) must be 0, 1 "
                           f"or 2, got {o!r}"])


class _Approximating(Algorithm):
    """A fixed-step scheme whose inputs may be polynomials of degree ``order`` through the
    history (cosim.approximation); order 0 holds them constant (the plain scheme)."""
    options = {"order": 0}
    order, first_step = 0, "explicit"

    def validate(self) -> None:
        _check_order(self)
        for key in ("refresh", "hermite"):
            r = self.opts.get(key, False)
            if not isinstance(r, bool) and not (key == "refresh" and r == "all"):
                expected = "true, false or all" if key == "refresh" else "true or false"
                raise ConfigError([f"algorithm {self.name!r}: option `{key}` must be {expected}, got {r!r}"])

    def setup(self, system) -> None:
        super().setup(system)
        self.order = int(self.opts["order"])
        if self.order:
            from .approximation import History
            self.hist = History(self.seq, self.order + 1)

    def initialize(self, t0: float) -> None:
        if self.order:
            self.hist.push(t0, self.seq)
            self.first_step = "explicit"

    def stats(self):
        return {"order": self.order, "first_step": self.first_step} if self.order else {}

    def _implicit_first_step(self, t: float, h: float) -> bool:
        """Order 2 needs the first step's inputs to be at least linear over the step, which
        no history gives: iterate it (rollback with FMU state) with the inputs interpolated
        between their values at t and the iterate at t + h, until the iterate reproduces
        itself (a contraction of factor O(h)). Returns False (the step not taken) when an FMU
        cannot save its state: the first step is then explicit and the global order 2."""
        from .approximation import set_approximated_inputs
        seq = self.seq
        if not all(i.capabilities is not None and i.capabilities.can_get_and_set_state for i in seq):
            return False
        interp = [i.fast_in and i.capabilities.can_interpolate_inputs for i in seq]
        if not any(interp):       # nobody would see the interpolation
            return False
        saved = {i.name: i.get_state(t) for i in seq}
        try:
            u = [i.input_values(seq) for i in seq]
            for it in range(30):
                for inst, ui, ip in zip(seq, u, interp):
                    if it:
                        inst.set_state(saved[inst.name], t)
                    if ip:
                        set_approximated_inputs(inst, seq, self.hist, t, 1, 0, end=ui, h=h)
                    else:                 # the value at the step's start, from the history
                        inst.set_real_inputs(self.hist.inputs(inst, [0])[1][0], t) if inst.fast_in else None
                for inst in seq:
                    inst.step(t, h)
                for inst in seq:
                    inst.read_outputs(t)
                g = [i.input_values(seq) for i in seq]
                d = max((abs(a - b) for gi, ui in zip(g, u) for a, b in zip(gi, ui)), default=0.0)
                scale = max((abs(a) for gi in g for a in gi), default=0.0)
                u = g
                if d <= 1e-13 * (1.0 + scale):
                    break
        finally:
            for inst in seq:
                inst.free_state(saved[inst.name])
        self.first_step = f"implicit ({it + 1} iterations)"
        self.hist.push(t + h, seq)
        return True


@register
class GaussSeidel(_Approximating):
    """Each FMU in turn, in the stepping order: inputs from the latest outputs (upstream FMUs
    are already at t + h), step, read its outputs. Inputs held constant over the step
    (``order`` 0, the default; first order), or interpolated through the history and the
    upstream FMUs' new outputs (``order`` 1, 2) for FMUs that interpolate inputs. A loop of
    direct feedthroughs is broken by the order (values one step old)."""
    name = "gauss-seidel"

    def setup(self, system) -> None:
        super().setup(system)
        self.calls = [(i.set_inputs, i.step, i.read_outputs) for i in self.seq]
        if self.order:
            self.step = self._step_approximated

    def step(self, t: float, h: float) -> float:
        seq = self.seq
        for set_inputs, step, read_outputs in self.calls:
            set_inputs(seq, t)
            step(t, h)
            read_outputs(t)
        return h

    def _step_approximated(self, t: float, h: float) -> float:
        from .approximation import set_approximated_inputs
        seq = self.seq
        if self.order == 2 and len(self.hist.times) == 1 and self._implicit_first_step(t, h):
            return h
        for pos, inst in enumerate(seq):
            set_approximated_inputs(inst, seq, self.hist, t, self.order, pos, h=h)
            inst.step(t, h)
            inst.read_outputs(t)
        self.hist.push(t + h, seq)
        return h


@register
class Jacobi(_Approximating):
    """Every FMU gets the outputs at t, then all step, then all outputs are read. Inputs held
    constant over the step (``order`` 0, the default; first order) or extrapolated from the
    history (``order`` 1, 2: global order 2, 3) for FMUs that interpolate inputs.

    ``refresh`` (default off): after the step, the new outputs are propagated through the
    FMUs with direct feedthrough (their inputs set at t + h, their outputs read again, as many
    passes as there are such FMUs), so that what is handed on at t + h is consistent at t + h:
    the textbook Jacobi (Kübler & Schiehlen 2000). Off, an output with direct feedthrough is
    read after the step from the inputs of the step's start and lags one step, as in libcosim's
    and FMPy's Jacobi (which our default matches). ``refresh=all``: one pass over every FMU in
    stepping order, its inputs set and its outputs read again whatever it declares, as
    OMSimulator's fixed-step master updates inputs after each step (``SystemWC::updateInputs``,
    each input read and set in connection order); for FMUs whose outputs or next step change
    when they are read after their inputs are set (docs/interop.md, "embrace").

    ``hermite`` (default off; with ``order`` >= 1): the inputs' derivatives come from the
    sources' own output derivatives (``maxOutputDerivativeOrder``) at t instead of the history,
    exact from the first step (no implicit first step is needed)."""
    name = "jacobi"
    options = {"order": 0, "refresh": False, "hermite": False}

    def setup(self, system) -> None:
        super().setup(system)
        self.refresh = self.opts["refresh"]
        self.hermite = bool(self.opts["hermite"]) and self.order > 0
        self.through = [] if not self.refresh else \
            list(self.seq) if self.refresh == "all" else feedthrough_instances(self.seq)

    def step(self, t: float, h: float) -> float:
        seq = self.seq
        if self.order == 2 and not self.hermite and len(self.hist.times) == 1 and self._implicit_first_step(t, h):
            return h
        if self.hermite:
            from .approximation import output_derivatives, set_hermite_inputs
            ders = output_derivatives(seq, self.order, t)
            for inst in seq:
                set_hermite_inputs(inst, seq, ders, self.hist, t, self.order)
        elif self.order:
            from .approximation import set_approximated_inputs
            for inst in seq:
                set_approximated_inputs(inst, seq, self.hist, t, self.order, 0, h=h)
        else:
            for inst in seq:
                inst.set_inputs(seq, t)
        for inst in seq:
            inst.step(t, h)
        for inst in seq:
            inst.read_outputs(t)
        if self.through:
            refresh(self.through, seq, t + h, passes=1 if self.refresh == "all" else None)
        if self.order:
            self.hist.push(t + h, seq)
        return h
