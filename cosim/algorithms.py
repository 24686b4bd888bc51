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
   call raises :class:`FmiCallError`; an FMU asking to end the run raises ``Terminated``.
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


@register
class GaussSeidel(Algorithm):
    """Each FMU in turn, in the stepping order: inputs from the latest outputs (upstream FMUs
    are already at t + h), step, read its outputs. Inputs held constant over the step;
    first order. A loop of direct feedthroughs is broken by the order (values one step old)."""
    name = "gauss-seidel"

    def setup(self, system) -> None:
        super().setup(system)
        self.calls = [(i.set_inputs, i.step, i.read_outputs) for i in self.seq]

    def step(self, t: float, h: float) -> float:
        seq = self.seq
        for set_inputs, step, read_outputs in self.calls:
            set_inputs(seq, t)
            step(t, h)
            read_outputs(t)
        return h

    def stats(self):
        return {}


@register
class Jacobi(Algorithm):
    """Every FMU gets the outputs at t, then all step, then all outputs are read. Inputs held
    constant over the step; first order. A direct feedthrough in a loop lags one step."""
    name = "jacobi"

    def step(self, t: float, h: float) -> float:
        seq = self.seq
        for inst in seq:
            inst.set_inputs(seq, t)
        for inst in seq:
            inst.step(t, h)
        for inst in seq:
            inst.read_outputs(t)
        return h

    def stats(self):
        return {}
