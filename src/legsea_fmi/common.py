"""legsea_fmi.common: what an FMU instance of a component does, for any FMI version (layer 2).

:class:`ComponentInstance` is the behaviour shared by the FMI 2.0 base class
(:class:`legsea_fmi.fmi2.ComponentSlave`, pythonfmu) and the FMI 3.0 one
(:class:`legsea_fmi.fmi3.ComponentSlave3`, pythonfmu3); each of those only gives its library's
variable types and calls (:class:`VariableTypes`), writes its modelDescription's
ModelStructure and maps its FMI calls onto the methods below. This module imports no FMI
library (an FMI 3 FMU bundles it without pythonfmu, an FMI 2 one without pythonfmu3) and no
physics: the component's declaration (:class:`legsea_core.component.Component`, whose
docstring is the contract of its functions) brings the functions.

The contract of a slave (written here only)
-------------------------------------------
A slave class sets one class attribute, ``component``, and is named after it
(``Component.name`` is the FMU's modelName); it overrides no FMI method. What it may
override are the lifecycle hooks below, for a slave that is more than its declaration's
pure functions (``NetworkBridge``: a network link). It may read ``state``, ``time``,
``constants_`` (None until the parameters are applied) and ``error`` (None or the message
that stopped the instance).

What the base classes guarantee:

- the variables: every parameter field by the one flattening rule of
  :mod:`legsea_core.component` (``gamma_x11``, ``Bm_1``, ``nominal.D``, NaN = derived),
  the inputs and the outputs, with units and descriptions, in that order; a complete
  ModelStructure (outputs with ``dependencies`` from the declared feedthrough, initial
  unknowns) and UnitDefinitions, so ``fmpy validate`` passes;
- parameters are held flattened by path (``self._p``), applied lazily
  (:meth:`_apply_parameters`: ``constants``, and before initialization the initial state);
- the component's ``evaluate`` runs at most once per (state, inputs, sample interval):
  outputs are served from the last evaluation; setting an input to a *different* value
  makes only the outputs with direct feedthrough stale (in initialization mode: every
  output) (:meth:`_output`, :meth:`_set_input`); ``step`` reuses that evaluation when the
  component's step needs it;
- the first input set of a new sample calls the component's ``latch`` (:meth:`_open_sample`);
- an error (bad parameter, rejected or failed step, non-finite output: every output is
  checked with ``math.isfinite`` after a step) is logged once through :meth:`_log_error`
  (the adapter's FMI status) and stops the instance: outputs then read NaN and every step
  returns False (fmi2Discard / fmi3Discard); no Python exception reaches the C layer;
- the FMU state (:meth:`_get_fmu_state`, :meth:`_set_fmu_state`) holds the parameters,
  inputs, the component's state, time and flags (pythonfmu's default saves only registered
  variables);
- directional derivatives (:meth:`legsea_directional_derivative`, :mod:`legsea_fmi.derivatives`)
  for the self-loading shim, which claims each instance at construction (:func:`legsea_fmi.constructed`).

Lifecycle hooks (no-ops by default, the FMI calls stay the base class's):
``_on_output()`` before an output is served; ``_on_initialized()`` when initialization
ends (after the parameters and ``check_experiment``); ``_step_component(t, h) -> bool``
the step itself, after the common checks (parameters applied, no error; the default runs
the component's ``step``, evaluates and checks the outputs); ``_on_terminate()`` at
``terminate``.

Adapters (the FMI 2 and FMI 3 base classes) give ``_types`` (:class:`VariableTypes`),
implement ``_log_error(message)`` and ``_set_other(vr, value)`` (a Real/Float64 that is
neither an input nor an output: a parameter, set through the library's own setter), may
override ``_first_step_problem(current_time)`` (FMI 3: the start time pythonfmu3 drops),
and call ``_register_variables()`` then ``_init_instance()`` in their ``__init__``.
"""
from __future__ import annotations

import copy
import math
from typing import Any, Dict, List, NamedTuple, Optional, Sequence

from legsea_core.component import Component, StepRejected
from legsea_fmi.derivatives import directional_derivative

__all__ = ["ComponentInstance", "VariableTypes", "check_declaration", "add_unit_definitions", "dependency_attributes"]


def dependency_attributes(d: Sequence[int]) -> Dict[str, str]:
    """A ModelStructure element's ``dependencies`` and ``dependenciesKind`` (all "dependent")."""
    return {"dependencies": " ".join(map(str, d)), "dependenciesKind": " ".join("dependent" for _ in d)}


class VariableTypes(NamedTuple):
    """One FMI version's variable classes and enums (pythonfmu's or pythonfmu3's)."""
    real: Any                # Real (FMI 2) or Float64 (FMI 3)
    string: Any
    causality: Any           # Fmi2Causality / Fmi3Causality
    variability: Any
    initial: Any
    units_in_type: bool      # the real type takes ``unit=`` (pythonfmu3); else to_xml writes them
    input_start: bool        # inputs declare ``start=0.0`` (FMI 3 requires a start on inputs)
    integer: Any = None      # Integer (FMI 2) or Int32 (FMI 3): the declarations' int parameters


def add_unit_definitions(root, units) -> None:
    """UnitDefinitions (one ``Unit`` per name) after the CoSimulation element, if any units."""
    from xml.etree.ElementTree import Element, SubElement
    units = sorted({u for u in units if u})
    if units and root.find("UnitDefinitions") is None:
        ud = Element("UnitDefinitions")
        for u in units:
            SubElement(ud, "Unit", {"name": u})
        root.insert(list(root).index(root.find("CoSimulation")) + 1, ud)


def check_declaration(cls) -> Component:
    """The class statement's checks (both FMI versions): a Component, and the class named after it."""
    decl = cls.component
    if not isinstance(decl, Component):
        raise TypeError(f"{cls.__name__}.component must be a legsea_core Component, got {decl!r}")
    if cls.__name__ != decl.name:
        raise TypeError(f"slave class {cls.__name__!r} must be named after its component {decl.name!r}")
    return decl


class ComponentInstance:
    """The FMI-version-independent behaviour of a slave of ``component`` (module docstring)."""

    component: Optional[Component] = None

    # ------------------------------------------------------------------ set-up (called by the adapter)

    def _init_parameters(self) -> None:
        """The flattened parameter values keyed by (group index,) + path, from the dataclass defaults."""
        self._pvars = self.component.variables()
        self._p: Dict[tuple, Any] = {v.path: v.start for v in self._pvars}

    def _register_variables(self) -> None:
        """Register the parameters, inputs and outputs of the declaration, in that order, in
        the library's types (``self._types``); ``self._units`` maps each name to its unit."""
        t: VariableTypes = self._types
        decl = self.component
        self._units: Dict[str, str] = getattr(self, "_units", {})
        self._init_parameters()
        for v in self._pvars:
            path = v.path

            def get(_p=path):
                return self._p[_p]

            if v.kind == "String":
                var = t.string(v.name, causality=t.causality.parameter, variability=t.variability[v.variability],
                               description=v.description, getter=get,
                               setter=lambda x, _p=path: self._set_parameter(_p, str(x)))
            elif v.kind == "Integer":     # no unit: FMI 2 Integer and FMI 3 Int32 have none
                var = t.integer(v.name, causality=t.causality.parameter, variability=t.variability[v.variability],
                                description=v.description, getter=get,
                                setter=lambda x, _p=path: self._set_parameter(_p, int(x)))
            else:
                var = t.real(v.name, causality=t.causality.parameter, variability=t.variability[v.variability],
                             description=v.description, getter=get,
                             setter=lambda x, _p=path: self._set_parameter(_p, float(x)),
                             **({"unit": v.unit or None} if t.units_in_type else {}))
            self._add(var, v.unit)
        self._u: List[float] = [0.0] * len(decl.inputs)
        self._vr_in: Dict[int, int] = {}
        for i, s in enumerate(decl.inputs):
            extra = {"unit": s.unit or None} if t.units_in_type else {}
            if t.input_start:
                extra["start"] = 0.0
            var = t.real(s.name, causality=t.causality.input, variability=t.variability.continuous,
                         description=s.description, getter=lambda i=i: self._u[i],
                         setter=lambda x, i=i: self._set_input(i, x), **extra)
            self._add(var, s.unit)
            self._vr_in[var.value_reference] = i
        self._vr_out: Dict[int, int] = {}
        self._direct = [bool(decl.feedthrough.get(s.name)) for s in decl.outputs]
        for i, s in enumerate(decl.outputs):
            var = t.real(s.name, causality=t.causality.output, variability=t.variability.continuous,
                         initial=t.initial.calculated, description=s.description,
                         getter=lambda i=i: self._output(i),
                         **({"unit": s.unit or None} if t.units_in_type else {}))
            self._add(var, s.unit)
            self._vr_out[var.value_reference] = i

    def _add(self, var, unit: str) -> None:
        self.register_variable(var, nested=False)
        self._units[var.name] = unit

    def _init_instance(self) -> None:
        decl = self.component
        ins = decl.input_names()
        self._dependencies = {o: tuple(d for d in ins if d in deps) for o, deps in decl.feedthrough.items()}
        self.state: Any = None
        self.time = getattr(self, "time", 0.0)
        self.constants_: Any = None
        self.error: Optional[str] = None
        self._initialized = False
        self._stepped = False
        self._params_changed = True
        self._sample_open = True        # inputs may be set without starting a new sample
        self._ev = None                 # (y, aux) of the last evaluation, for self.state
        self._ev_h: Optional[float] = None
        self._ev_inputs_stale = False   # an input changed since that evaluation
        import legsea_fmi                # whichever copy was imported first (legsea_fmi's docstring)
        note = getattr(legsea_fmi, "constructed", None)
        if note is not None:
            note(self)

    def _structure(self, key: Dict[str, int]) -> List[tuple]:
        """The ModelStructure, once for both FMI versions: per output (declaration order) its name,
        the variables it depends on directly (the declared feedthrough) and those it depends on at
        initialization (the parameters and the inputs ``initial_feedthrough`` names; None when the
        declaration says nothing), each as the sorted ``key[name]`` (FMI 2: the variable's index in
        ModelVariables; FMI 3: its value reference)."""
        init = self.component.initial_feedthrough
        params = sorted(key[v.name] for v in self.vars.values() if v.causality.name == "parameter")
        out = []
        for s in self.component.outputs:
            deps = sorted(key[i] for i in self._dependencies.get(s.name, ()))
            initial = None if init is None else sorted(params + [key[i] for i in init.get(s.name, ())])
            out.append((s.name, deps, initial))
        return out

    def _set_parameter(self, path: tuple, value) -> None:
        self._p[path] = value
        self._params_changed = True

    # ------------------------------------------------------------------ hooks of the adapter

    def _log_error(self, message: str) -> None:          # pragma: no cover - adapters override
        raise NotImplementedError

    def _set_other(self, vr: int, value) -> None:        # pragma: no cover - adapters override
        raise NotImplementedError

    def _first_step_problem(self, current_time: float) -> Optional[str]:
        return None

    # ------------------------------------------------------------------ lifecycle hooks of a slave

    def _on_output(self) -> None:
        """Before an output is served (e.g. a handshake that gives the outputs in initialization mode)."""

    def _on_initialized(self) -> None:
        """When initialization ends, after the parameters and ``check_experiment``."""

    def _on_terminate(self) -> None:
        """At ``terminate`` (e.g. close a link)."""

    # ------------------------------------------------------------------ errors

    def _fail(self, message: str) -> None:
        if self.error is None:
            self.error = message
            self._log_error(f"{self.instance_name}: {message}")

    # ------------------------------------------------------------------ parameters and evaluation

    def _apply_parameters(self) -> None:
        self._params_changed = False
        decl = self.component
        try:
            groups = decl.groups_from(self._p)
            self.constants_ = decl.constants(*groups)
            self.error = None
            if not self._initialized:
                self.state = decl.initial_state(self.constants_, self.time)
        except Exception as exc:   # never let an exception reach the C layer
            self.constants_ = None
            self.error = None
            self._fail(str(exc))
        self._ev = None

    def _evaluate(self, h: float):
        self._ev = self.component.evaluate(self.constants_, self.state, self._u, h)
        self._ev_h = h
        self._ev_inputs_stale = False
        return self._ev

    def _output(self, i: int) -> float:
        self._on_output()
        if self._params_changed:
            self._apply_parameters()
        if self.error is not None:
            return math.nan
        # in initialization mode every output may depend on the inputs (InitialUnknowns without
        # dependencies: on all knowns), e.g. SampleDelay's outputs are its inputs until it is primed
        if self._ev is None or (self._ev_inputs_stale and self._direct[i]) or \
                (self._ev_inputs_stale and not self._initialized):
            try:
                self._evaluate(self.component.sample_interval(self.state))
            except Exception as exc:
                self._fail(f"computing outputs failed: {exc}")
                return math.nan
        return float(self._ev[0][i])

    def _set_input(self, i: int, value) -> None:
        value = float(value)
        if value != self._u[i] or value != value:
            self._u[i] = value
            self._ev_inputs_stale = True

    def _open_sample(self) -> None:
        """The first input set after a step (or initialization) starts a new sample: latch."""
        if not self._sample_open:
            self._sample_open = True
            latch = self.component.latch
            if latch is not None and self.state is not None and self.error is None:
                self.state = latch(self.state, list(self._u))
                self._ev = None

    # ------------------------------------------------------------------ the FMI calls, version-free

    def _enter_initialization(self) -> None:
        if not self._initialized:
            self._params_changed = True   # the initial state is taken at the start time

    def _exit_initialization(self, stop: Optional[float]) -> None:
        if self._params_changed:
            self._apply_parameters()
        check = self.component.check_experiment
        if check is not None and self.error is None and self.constants_ is not None:
            try:
                check(self.constants_, self.time, stop)
            except Exception as exc:   # refused: logged as an FMI error, never raised into the C layer
                self._fail(str(exc))
        self._initialized = True
        self._sample_open = False
        self._on_initialized()

    def _get_values(self, vrs: Sequence[int]) -> List[float]:
        out, ins, g = self._vr_out, self._vr_in, self.vars
        vals = []
        for vr in vrs:
            i = out.get(vr)
            if i is not None:
                vals.append(self._output(i))
            else:
                j = ins.get(vr)
                vals.append(self._u[j] if j is not None else float(g[vr].getter()))
        return vals

    def _set_values(self, vrs: Sequence[int], values: Sequence[float]) -> None:
        self._open_sample()
        ins = self._vr_in
        for vr, v in zip(vrs, values):
            i = ins.get(vr)
            if i is not None:
                self._set_input(i, v)
            else:
                self._set_other(vr, v)

    def _do_step(self, current_time: float, step_size: float) -> bool:
        if self._params_changed:
            self._apply_parameters()
        if self.error is None and not self._stepped:
            problem = self._first_step_problem(current_time)
            if problem:
                self._fail(problem)
        if self.error is not None:
            self._log_error(f"{self.instance_name}: cannot step at t={round(current_time, 12)!r}: {self.error}")
            return False
        self._sample_open = False
        return self._step_component(current_time, step_size)

    def _step_component(self, current_time: float, step_size: float) -> bool:
        """The step after the common checks: the component's ``step``, the evaluation of the
        outputs at the new state, each output checked finite (a hook: see the module docstring)."""
        decl = self.component
        try:
            aux = None
            if decl.step_uses_evaluation:
                if self._ev is None or self._ev_inputs_stale or self._ev_h != step_size:
                    self._evaluate(step_size)
                aux = self._ev[1]
            self.state = decl.step(self.constants_, self.state, self._u, current_time, step_size, aux)
            self.time = current_time + step_size
            self._stepped = True
            self._evaluate(decl.sample_interval(self.state))
        except StepRejected as exc:
            self._ev = None
            self._fail(str(exc))
            return False
        except Exception as exc:
            self._ev = None
            self._fail(f"step at t={round(current_time, 12)!r} failed: {exc}")
            return False
        for name, v in zip(decl.output_names(), self._ev[0]):
            if not math.isfinite(v):
                self._fail(f"non-finite output {name}={v!r} after the step at t={round(current_time, 12)!r} "
                           f"(h={step_size!r})")
                return False
        return True

    # ------------------------------------------------------------------ directional derivatives

    def legsea_directional_derivative(self, unknowns: Sequence[int], knowns: Sequence[int],
                                      seed: Sequence[float]):
        """GetDirectionalDerivative of this instance (the self-loading shim calls it): a list of
        floats, or a str saying why not (:func:`legsea_fmi.derivatives.directional_derivative`)."""
        return directional_derivative(self, unknowns, knowns, seed)

    # ------------------------------------------------------------------ FMU state

    def _get_fmu_state(self):
        return {"parameters": [[list(p), v] for p, v in self._p.items()],
                "inputs": list(self._u), "state": copy.deepcopy(self.state), "time": self.time,
                "initialized": self._initialized, "stepped": self._stepped,
                "sample_open": self._sample_open, "error": self.error}

    def _set_fmu_state(self, st) -> None:
        self._p = {tuple(p): v for p, v in st["parameters"]}
        self._u = list(st["inputs"])
        self._initialized = st["initialized"]
        self._stepped = st.get("stepped", self._initialized)
        self._sample_open = st["sample_open"]
        self.time = st["time"]
        # constants are rebuilt from the restored parameters, then the state is restored
        self._apply_parameters()
        self.state = copy.deepcopy(st["state"])
        self.error = st["error"] if self.error is None else self.error
        self._ev = None
