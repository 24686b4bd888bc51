"""Coupling benchmarks: small linear FMUs whose coupled systems have analytic solutions.

Each benchmark FMU is an affine linear time-invariant subsystem (``lti_fmu.c``)

    x' = A x + B u + b0,   y = C x + D u + d0,   e = 1/2 [x;u]^T Q [x;u]

declared here once (``MODELS``: variables, units, parameters, the matrices as arithmetic
expressions of the parameters). From the declaration come the C header ``model.h`` that the
one C source includes, and the modelDescription (ModelStructure with Outputs, Derivatives and
InitialUnknowns whose ``dependencies`` are the declared non-zero entries, units, capability
flags). The FMU integrates its subsystem exactly (matrix exponential of the system augmented
with the input polynomial), so that in a coupled run only the coupling error is left; see
``docs/benchmarks.md``.

``build(name, dest)`` compiles ``MODELS[name]`` with the machine's C compiler (the lookup of
``cosim.chost``) against fmpy's FMI headers and writes ``dest/<name>.fmu``.
``cosim.benchmarks.analytic`` holds the exact solutions, ``cosim.benchmarks.systems`` writes the
benchmarks' ``.ssd`` files and runs them.
"""
from __future__ import annotations

import hashlib
import re
import subprocess
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple
from xml.sax.saxutils import quoteattr

from ..chost import c_compiler, fmi_headers
from ..errors import ConfigError, CosimError

SOURCE = Path(__file__).with_name("lti_fmu.c")
CALLS = "n_doStep"        # the diagnostic output every benchmark FMU has

# SI units used by the benchmarks, as FMI 2.0 BaseUnit exponents
UNITS: Dict[str, Dict[str, int]] = {
    "1": {},
    "s": {"s": 1},
    "kg": {"kg": 1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "J": {"kg": 1, "m": 2, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "1/s": {"s": -1},
}
_DERIVATIVE_UNIT = {"m": "m/s", "m/s": "m/s2", "1": "1/s"}
UNITS["m/s2"] = {"m": 1, "s": -2}


@dataclass(frozen=True)
class Param:
    name: str
    start: float
    unit: str = "1"
    description: str = ""
    min: Optional[float] = None
    positive: bool = False           # strictly > 0 (checked by the FMU at exitInitializationMode)


@dataclass(frozen=True)
class Var:
    name: str
    unit: str = "1"
    description: str = ""


@dataclass(frozen=True)
class Output:
    """A linear output y = sum C[state]*state + sum D[input]*input + d0 (expressions)."""
    var: Var
    C: Dict[str, str] = field(default_factory=dict)
    D: Dict[str, str] = field(default_factory=dict)
    d0: str = "0"


@dataclass(frozen=True)
class Energy:
    """A quadratic output e = 1/2 z^T Q z, z = (states, inputs); ``Q`` lists the upper triangle
    by (name, name) pairs (the lower one is mirrored)."""
    var: Var
    Q: Dict[Tuple[str, str], str] = field(default_factory=dict)


@dataclass(frozen=True)
class Model:
    name: str
    description: str
    states: Tuple[Var, ...]
    inputs: Tuple[Var, ...]
    params: Tuple[Param, ...]
    A: Dict[Tuple[str, str], str]
    B: Dict[Tuple[str, str], str] = field(default_factory=dict)
    b0: Dict[str, str] = field(default_factory=dict)
    outputs: Tuple[Output, ...] = ()
    energies: Tuple[Energy, ...] = ()
    step_limit: Optional[float] = None   # a parameter h_max_accepted with this start value

    # -- derived
    def start_param(self, state: str) -> str:
        return f"{state}_start"

    def all_params(self) -> List[Param]:
        """The declared parameters, a start parameter for each state not declared, and
        h_max_accepted where the model has a step limit."""
        declared = {p.name for p in self.params}
        ps = list(self.params) + [Param(self.start_param(s.name), 0.0, s.unit, f"initial value of {s.name}")
                                  for s in self.states if self.start_param(s.name) not in declared]
        if self.step_limit is not None:
            ps.append(Param("h_max_accepted", self.step_limit, "s",
                            "longest step accepted; a longer doStep returns fmi2Discard", positive=True))
        return ps


def _mass_spring(i: str, m: str, k: str, c: str, with_start: float, desc: str,
                 step_limit: Optional[float] = None, name: Optional[str] = None) -> Model:
    """S1 of the dual-mass oscillator: m x'' = -k x - c x' + F (F an input), outputs x, v and
    the energy 1/2 m v^2 + 1/2 k x^2."""
    x, v = f"x{i}", f"v{i}"
    return Model(
        name=name or f"dualmass_s{i}", description=desc,
        states=(Var(x, "m", f"position of mass {i}"), Var(v, "m/s", f"velocity of mass {i}")),
        inputs=(Var("F", "N", "coupling force on the mass"),),
        params=(Param(m, 1.0, "kg", f"mass {i}", positive=True), Param(k, 10.0, "N/m", "spring to the wall", min=0.0),
                Param(c, 0.2, "N.s/m", "damper to the wall", min=0.0),
                Param(f"{x}_start", with_start, "m", f"initial value of {x}"),
                Param(f"{v}_start", 0.0, "m/s", f"initial value of {v}")),
        A={(x, v): "1", (v, x): f"-{k}/{m}", (v, v): f"-{c}/{m}"},
        B={(v, "F"): f"1/{m}"},
        energies=(Energy(Var(f"E{i}", "J", f"energy of mass {i} and its spring to the wall"),
                         {(x, x): k, (v, v): m}),),
        step_limit=step_limit)


_DUALMASS_S1 = _mass_spring("1", "m1", "k1", "c1", 0.0, "Dual-mass oscillator, S1: m1 x1'' = -k1 x1 - c1 x1' + F")
_DUALMASS_S2 = Model(
    name="dualmass_s2",
    description="Dual-mass oscillator, S2: m2 x2'' = -k3 x2 - c3 x2' - F, F = k2 (x2 - x1) + c2 (v2 - v1)",
    states=(Var("x2", "m", "position of mass 2"), Var("v2", "m/s", "velocity of mass 2")),
    inputs=(Var("x1", "m", "position of mass 1"), Var("v1", "m/s", "velocity of mass 1")),
    params=(Param("m2", 1.0, "kg", "mass 2", positive=True), Param("k2", 10.0, "N/m", "coupling spring", min=0.0),
            Param("k3", 20.0, "N/m", "spring to the wall", min=0.0),
            Param("c2", 0.5, "N.s/m", "coupling damper", min=0.0), Param("c3", 0.3, "N.s/m", "damper to the wall", min=0.0),
            Param("x2_start", 0.5, "m", "initial value of x2"), Param("v2_start", 0.0, "m/s", "initial value of v2")),
    A={("x2", "v2"): "1", ("v2", "x2"): "-(k3 + k2)/m2", ("v2", "v2"): "-(c3 + c2)/m2"},
    B={("v2", "x1"): "k2/m2", ("v2", "v1"): "c2/m2"},
    outputs=(Output(Var("F", "N", "coupling force k2 (x2 - x1) + c2 (v2 - v1), on mass 1"),
                    C={"x2": "k2", "v2": "c2"}, D={"x1": "-k2", "v1": "-c2"}),),
    energies=(Energy(Var("E2", "J", "energy of mass 2, its spring to the wall and the coupling spring"),
                     {("x2", "x2"): "k3 + k2", ("x2", "x1"): "-k2", ("x1", "x1"): "k2", ("v2", "v2"): "m2"}),))



def _spring_mass(i: str, j: str, k_wall: str, desc: str, energy_of_coupling: bool) -> Model:
    """Two masses, three springs, displacement-displacement split: mass i with its spring to
    the wall and the coupling spring, driven by the other mass's position u_j:
    m_i u_i'' = -k_wall u_i - k12 (u_i - u_j). Energy output: 1/2 m v^2 + 1/2 k_wall u^2, plus
    the coupling spring's 1/2 k12 (u_i - u_j)^2 in one of the two (S2), so that E1 + E2 is the
    total energy once both are at the same time (Gauss-Seidel)."""
    u, v, m = f"u{i}", f"v{i}", f"m{i}"
    Q = {(u, u): k_wall, (v, v): m}
    if energy_of_coupling:
        Q = {(u, u): f"{k_wall} + k12", (u, f"u{j}"): "-k12", (f"u{j}", f"u{j}"): "k12", (v, v): m}
    return Model(
        name=f"springs_s{i}", description=desc,
        states=(Var(u, "m", f"position of mass {i}"), Var(v, "m/s", f"velocity of mass {i}")),
        inputs=(Var(f"u{j}", "m", f"position of mass {j}"),),
        params=(Param(m, 1.0, "kg", f"mass {i}", positive=True),
                Param(k_wall, 39.47841760435743, "N/m", "spring to the wall (4 pi^2)", min=0.0),
                Param("k12", 157.91367041742973, "N/m", "coupling spring (16 pi^2)", min=0.0),
                Param(f"{u}_start", 1.0 if i == "1" else 0.0, "m", f"initial value of {u}"),
                Param(f"{v}_start", 0.0, "m/s", f"initial value of {v}")),
        A={(u, v): "1", (v, u): f"-({k_wall} + k12)/{m}"},
        B={(v, f"u{j}"): f"k12/{m}"},
        energies=(Energy(Var(f"E{i}", "J", f"energy of mass {i}, its spring to the wall"
                             + (" and the coupling spring" if energy_of_coupling else "")), Q),))


MODELS: Dict[str, Model] = {m.name: m for m in (
    _DUALMASS_S1,
    _DUALMASS_S2,
    _spring_mass("1", "2", "k1", "Two masses, three springs, S1: m1 u1'' = -k1 u1 - k12 (u1 - u2)", False),
    _spring_mass("2", "1", "k3", "Two masses, three springs, S2: m2 u2'' = -k3 u2 - k12 (u2 - u1)", True),
    _mass_spring("1", "m1", "k1", "c1", 0.0,
                 "Dual-mass oscillator S1 that discards steps longer than h_max_accepted",
                 step_limit=0.01, name="dualmass_s1_discard"),
    Model(name="loop_s1", description="Algebraic loop, S1: x' = -x + u, y = x + alpha u",
          states=(Var("x", "1", "state"),), inputs=(Var("u", "1", "input"),),
          params=(Param("alpha", 1.5, "1", "feedthrough of S1"), Param("x_start", 1.0, "1", "initial value of x")),
          A={("x", "x"): "-1"}, B={("x", "u"): "1"},
          outputs=(Output(Var("y", "1", "x + alpha u"), C={"x": "1"}, D={"u": "alpha"}),)),
    Model(name="loop_s2", description="Algebraic loop, S2: y = beta u",
          states=(), inputs=(Var("u", "1", "input"),), params=(Param("beta", -1.0, "1", "gain of S2"),),
          A={}, outputs=(Output(Var("y", "1", "beta u"), D={"u": "beta"}),)),
    Model(name="linloop_a", description="Linear loop, A: y = a0 + a1 u (x1 = 1 - x3)",
          states=(), inputs=(Var("u", "1", "input"),),
          params=(Param("a0", 1.0, "1", "offset"), Param("a1", -1.0, "1", "gain")),
          A={}, outputs=(Output(Var("y", "1", "a0 + a1 u"), D={"u": "a1"}, d0="a0"),)),
    Model(name="linloop_b", description="Linear loop, B: y = c0 + c1 u (x3 = (1 - x1)/2)",
          states=(), inputs=(Var("u", "1", "input"),),
          params=(Param("c0", 0.5, "1", "offset"), Param("c1", -0.5, "1", "gain")),
          A={}, outputs=(Output(Var("y", "1", "c0 + c1 u"), D={"u": "c1"}, d0="c0"),)),
    # quarter car, two splits (docs/benchmarks.md): "d" outputs displacement and velocity, "f"
    # the suspension force with direct feedthrough
    Model(name="quartercar_wheel_d",
          description="Quarter car, wheel: m_w x_w'' = -k_w (x_w - z_road) + F (F the suspension force, input)",
          states=(Var("x_w", "m", "wheel position"), Var("v_w", "m/s", "wheel velocity")),
          inputs=(Var("F", "N", "suspension force on the wheel"),),
          params=(Param("m_w", 40.0, "kg", "wheel mass", positive=True), Param("k_w", 150e3, "N/m", "tyre stiffness", min=0.0),
                  Param("z_road", 0.1, "m", "road height (a step at t = 0)"),
                  Param("x_w_start", 0.0, "m", "initial value of x_w"), Param("v_w_start", 0.0, "m/s", "initial value of v_w")),
          A={("x_w", "v_w"): "1", ("v_w", "x_w"): "-k_w/m_w"}, B={("v_w", "F"): "1/m_w"},
          b0={"v_w": "k_w*z_road/m_w"}),
    Model(name="quartercar_chassis_f",
          description="Quarter car, chassis: m_c x_c'' = -F, F = k_c (x_c - x_w) + d_c (v_c - v_w)",
          states=(Var("x_c", "m", "chassis position"), Var("v_c", "m/s", "chassis velocity")),
          inputs=(Var("x_w", "m", "wheel position"), Var("v_w", "m/s", "wheel velocity")),
          params=(Param("m_c", 400.0, "kg", "chassis mass", positive=True), Param("k_c", 15e3, "N/m", "suspension stiffness", min=0.0),
                  Param("d_c", 1e3, "N.s/m", "suspension damping", min=0.0),
                  Param("x_c_start", 0.0, "m", "initial value of x_c"), Param("v_c_start", 0.0, "m/s", "initial value of v_c")),
          A={("x_c", "v_c"): "1", ("v_c", "x_c"): "-k_c/m_c", ("v_c", "v_c"): "-d_c/m_c"},
          B={("v_c", "x_w"): "k_c/m_c", ("v_c", "v_w"): "d_c/m_c"},
          outputs=(Output(Var("F", "N", "suspension force on the wheel"), C={"x_c": "k_c", "v_c": "d_c"},
                          D={"x_w": "-k_c", "v_w": "-d_c"}),)),
    Model(name="quartercar_chassis_d", description="Quarter car, chassis: m_c x_c'' = -F (F the suspension force on the wheel, input)",
          states=(Var("x_c", "m", "chassis position"), Var("v_c", "m/s", "chassis velocity")),
          inputs=(Var("F", "N", "suspension force on the wheel"),),
          params=(Param("m_c", 400.0, "kg", "chassis mass", positive=True),
                  Param("x_c_start", 0.0, "m", "initial value of x_c"), Param("v_c_start", 0.0, "m/s", "initial value of v_c")),
          A={("x_c", "v_c"): "1"}, B={("v_c", "F"): "-1/m_c"}),
    Model(name="quartercar_wheel_f",
          description="Quarter car, wheel and suspension: m_w x_w'' = -k_w (x_w - z_road) + F, "
                      "F = k_c (x_c - x_w) + d_c (v_c - v_w)",
          states=(Var("x_w", "m", "wheel position"), Var("v_w", "m/s", "wheel velocity")),
          inputs=(Var("x_c", "m", "chassis position"), Var("v_c", "m/s", "chassis velocity")),
          params=(Param("m_w", 40.0, "kg", "wheel mass", positive=True), Param("k_w", 150e3, "N/m", "tyre stiffness", min=0.0),
                  Param("k_c", 15e3, "N/m", "suspension stiffness", min=0.0),
                  Param("d_c", 1e3, "N.s/m", "suspension damping", min=0.0),
                  Param("z_road", 0.1, "m", "road height (a step at t = 0)"),
                  Param("x_w_start", 0.0, "m", "initial value of x_w"), Param("v_w_start", 0.0, "m/s", "initial value of v_w")),
          A={("x_w", "v_w"): "1", ("v_w", "x_w"): "-(k_w + k_c)/m_w", ("v_w", "v_w"): "-d_c/m_w"},
          B={("v_w", "x_c"): "k_c/m_w", ("v_w", "v_c"): "d_c/m_w"}, b0={"v_w": "k_w*z_road/m_w"},
          outputs=(Output(Var("F", "N", "suspension force on the wheel"), C={"x_w": "-k_c", "v_w": "-d_c"},
                          D={"x_c": "k_c", "v_c": "d_c"}),)),
)}

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_C_RESERVED = {"auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else",
               "enum", "extern", "float", "for", "goto", "if", "int", "long", "register", "return",
               "short", "signed", "sizeof", "static", "struct", "switch", "typedef", "union",
               "unsigned", "void", "volatile", "while", "p", "A", "B", "b0", "C", "D", "d0", "Q"}


def _names(expr: str) -> set:
    return set(_IDENT.findall(expr))


def check_model(m: Model) -> None:
    """The declaration is consistent: names unique, matrix keys name states/inputs, expressions
    use parameters only, units known. Raises CosimError listing every problem."""
    problems = []
    st = [s.name for s in m.states]
    ins = [u.name for u in m.inputs]
    outs = [o.var.name for o in m.outputs] + [e.var.name for e in m.energies]
    params = [p.name for p in m.all_params()]
    allnames = st + outs + ins + [f"der({s})" for s in st] + params + [CALLS]
    dup = {n for n in allnames if allnames.count(n) > 1}
    if dup:
        problems.append(f"names used twice: {', '.join(sorted(dup))}")
    for p in m.all_params():
        if not _IDENT.fullmatch(p.name) or p.name in _C_RESERVED:
            problems.append(f"parameter {p.name!r} is not usable as a C identifier")
    exprs = []
    for (i, j), e in m.A.items():
        if i not in st or j not in st:
            problems.append(f"A[{i}, {j}]: both must be states")
        exprs.append(e)
    for (i, j), e in m.B.items():
        if i not in st or j not in ins:
            problems.append(f"B[{i}, {j}]: a state and an input expected")
        exprs.append(e)
    for i, e in m.b0.items():
        if i not in st:
            problems.append(f"b0[{i}]: not a state")
        exprs.append(e)
    for o in m.outputs:
        problems += [f"output {o.var.name}: C[{k}] is not a state" for k in o.C if k not in st]
        problems += [f"output {o.var.name}: D[{k}] is not an input" for k in o.D if k not in ins]
        exprs += list(o.C.values()) + list(o.D.values()) + [o.d0]
    for e in m.energies:
        problems += [f"energy {e.var.name}: Q[{a}, {b}] names no state or input"
                     for a, b in e.Q if a not in st + ins or b not in st + ins]
        exprs += list(e.Q.values())
    for e in exprs:
        bad = _names(e) - set(params)
        if bad:
            problems.append(f"expression {e!r} uses {', '.join(sorted(bad))}, which are not parameters")
    for v in list(m.states) + list(m.inputs) + [o.var for o in m.outputs] + [e.var for e in m.energies]:
        if v.unit not in UNITS:
            problems.append(f"variable {v.name}: unit {v.unit!r} is not in UNITS")
    if problems:
        raise CosimError(f"benchmark model {m.name}: " + "; ".join(problems))


# ----------------------------------------------------------------------------- value references

def variables(m: Model) -> List[dict]:
    """The ScalarVariables in value-reference order (the order lti_fmu.c assumes):
    states, linear outputs, energies, inputs, der(states), parameters, the doStep counter."""
    out = []
    for s in m.states:
        out.append(dict(name=s.name, kind="state", unit=s.unit, description=s.description))
    for o in m.outputs:
        out.append(dict(name=o.var.name, kind="output", unit=o.var.unit, description=o.var.description))
    for e in m.energies:
        out.append(dict(name=e.var.name, kind="energy", unit=e.var.unit, description=e.var.description))
    for u in m.inputs:
        out.append(dict(name=u.name, kind="input", unit=u.unit, description=u.description))
    for s in m.states:
        out.append(dict(name=f"der({s.name})", kind="derivative", unit=_DERIVATIVE_UNIT.get(s.unit, s.unit + "/s"),
                        description=f"time derivative of {s.name}", of=s.name))
    for p in m.all_params():
        out.append(dict(name=p.name, kind="parameter", unit=p.unit, description=p.description, param=p))
    out.append(dict(name=CALLS, kind="counter", unit="1",
                    description="doStep calls of this instance (discarded ones included; not restored by fmi2SetFMUstate)"))
    for vr, v in enumerate(out):
        v["vr"] = vr
        v["index"] = vr + 1
    return out


def _dependencies(m: Model) -> Dict[str, Tuple[set, set]]:
    """For each unknown (output or der(state)): (states and inputs it depends on while
    stepping, the same at initialization with states replaced by their start parameters and
    the parameters in its expressions added)."""
    st = {s.name for s in m.states}
    deps: Dict[str, Tuple[set, set]] = {}

    def init_of(names: set, exprs) -> set:
        r = {m.start_param(n) if n in st else n for n in names}
        for e in exprs:
            r |= _names(e)
        return r
    deps[CALLS] = (set(), set())
    for s in m.states:
        deps[s.name] = ({s.name}, {m.start_param(s.name)})
    for o in m.outputs:
        known = set(o.C) | set(o.D)
        deps[o.var.name] = (known, init_of(known, list(o.C.values()) + list(o.D.values()) + [o.d0]))
    for e in m.energies:
        known = {a for a, _ in e.Q} | {b for _, b in e.Q}
        deps[e.var.name] = (known, init_of(known, e.Q.values()))
    for s in m.states:
        row = {j for (i, j) in m.A if i == s.name} | {j for (i, j) in m.B if i == s.name}
        exprs = [e for (i, _), e in m.A.items() if i == s.name] + [e for (i, _), e in m.B.items() if i == s.name]
        exprs += [m.b0[s.name]] if s.name in m.b0 else []
        deps[f"der({s.name})"] = (row, init_of(row, exprs))
    return deps


# ----------------------------------------------------------------------------- generated files

def _c_double(v: float) -> str:
    if v != v:
        return "NAN"
    if v in (float("inf"), float("-inf")):
        return "INFINITY" if v > 0 else "-INFINITY"
    return repr(float(v))


def header(m: Model, guid: str) -> str:
    """model.h for lti_fmu.c: sizes, parameter table, and model_matrices() with the declared
    expressions (row major; Q as NQ blocks of (NX+NU)^2)."""
    check_model(m)
    st = [s.name for s in m.states]
    ins = [u.name for u in m.inputs]
    z = st + ins
    params = m.all_params()
    nx, nu, ny, nq = len(st), len(ins), len(m.outputs), len(m.energies)
    nxa, nua, nza = max(nx, 1), max(nu, 1), max(nx + nu, 1)
    pidx = {p.name: i for i, p in enumerate(params)}
    L = [f"/* generated by cosim.benchmarks from the declaration of {m.name}; do not edit */",
         "#ifndef BENCH_MODEL_H", "#define BENCH_MODEL_H",
         f'#define MODEL_NAME "{m.name}"', f'#define MODEL_GUID "{guid}"',
         f"#define NX {nx}", f"#define NU {nu}", f"#define NY {ny}", f"#define NQ {nq}",
         f"#define NP {len(params)}",
         f"#define HAS_STEP_LIMIT {1 if m.step_limit is not None else 0}"]
    if m.step_limit is not None:
        L.append(f"#define VR_H_MAX (VR_P + {pidx['h_max_accepted']})")
    L.append("static const char *const PARAM_NAMES[NP] = {" + ", ".join(f'"{p.name}"' for p in params) + "};")
    L.append("static const double PARAM_START[NP] = {" + ", ".join(_c_double(p.start) for p in params) + "};")
    L.append("static const double PARAM_MIN[NP] = {" + ", ".join(
        _c_double(p.min) if p.min is not None else "-INFINITY" for p in params) + "};")
    L.append("static const int PARAM_POSITIVE[NP] = {" + ", ".join("1" if p.positive else "0" for p in params) + "};")
    L.append("static const int PARAM_INF_OK[NP] = {" + ", ".join(
        "1" if p.name == "h_max_accepted" else "0" for p in params) + "};")
    L.append("static const int STATE_START[" + str(nxa) + "] = {" +
             (", ".join(str(pidx[m.start_param(s)]) for s in st) or "0") + "};")
    L.append("static void model_matrices(const double *p, double *A, double *B, double *b0, double *C,")
    L.append("                           double *D, double *d0, double *Q) {")
    for i, p in enumerate(params):
        L.append(f"    const double {p.name} = p[{i}];")
    L.append(f"    for (int i = 0; i < {nxa * nxa}; i++) A[i] = 0.0;")
    L.append(f"    for (int i = 0; i < {nxa * nua}; i++) B[i] = 0.0;")
    L.append(f"    for (int i = 0; i < {nxa}; i++) b0[i] = 0.0;")
    L.append(f"    for (int i = 0; i < {max(ny, 1) * nxa}; i++) C[i] = 0.0;")
    L.append(f"    for (int i = 0; i < {max(ny, 1) * nua}; i++) D[i] = 0.0;")
    L.append(f"    for (int i = 0; i < {max(ny, 1)}; i++) d0[i] = 0.0;")
    L.append(f"    for (int i = 0; i < {max(nq, 1) * nza * nza}; i++) Q[i] = 0.0;")
    for (i, j), e in m.A.items():
        L.append(f"    A[{st.index(i) * nxa + st.index(j)}] = {e};   /* {i} <- {j} */")
    for (i, j), e in m.B.items():
        L.append(f"    B[{st.index(i) * nua + ins.index(j)}] = {e};   /* {i} <- {j} */")
    for i, e in m.b0.items():
        L.append(f"    b0[{st.index(i)}] = {e};")
    for k, o in enumerate(m.outputs):
        for j, e in o.C.items():
            L.append(f"    C[{k * nxa + st.index(j)}] = {e};   /* {o.var.name} <- {j} */")
        for j, e in o.D.items():
            L.append(f"    D[{k * nua + ins.index(j)}] = {e};   /* {o.var.name} <- {j} */")
        L.append(f"    d0[{k}] = {o.d0};")
    for k, en in enumerate(m.energies):
        for (a, b), e in en.Q.items():
            ia, ib = z.index(a), z.index(b)
            L.append(f"    Q[{k * nza * nza + ia * nza + ib}] = {e};   /* {en.var.name}: {a} {b} */")
            if ia != ib:
                L.append(f"    Q[{k * nza * nza + ib * nza + ia}] = {e};")
    used = set().union(*[_names(e) for e in list(m.A.values()) + list(m.B.values()) + list(m.b0.values())
                         + [x for o in m.outputs for x in list(o.C.values()) + list(o.D.values()) + [o.d0]]
                         + [x for en in m.energies for x in en.Q.values()]] or [set()])
    for p in params:
        if p.name not in used:
            L.append(f"    (void){p.name};")
    L += ["}", "#endif", ""]
    return "\n".join(L)


def model_description(m: Model, guid: str) -> str:
    """The FMI 2.0 co-simulation modelDescription.xml of ``m`` (fmpy's validation passes)."""
    check_model(m)
    vs = variables(m)
    by_name = {v["name"]: v for v in vs}
    deps = _dependencies(m)
    units = sorted({v["unit"] for v in vs})
    q = quoteattr
    L = ['<?xml version="1.0" encoding="UTF-8"?>',
         f'<fmiModelDescription fmiVersion="2.0" modelName={q(m.name)} guid={q(guid)} '
         f'description={q(m.description)} generationTool="cosim.benchmarks" '
         'variableNamingConvention="structured" numberOfEventIndicators="0">',
         f'  <CoSimulation modelIdentifier={q(m.name)} needsExecutionTool="false" '
         'canHandleVariableCommunicationStepSize="true" canInterpolateInputs="true" '
         'maxOutputDerivativeOrder="2" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" '
         'canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" '
         'providesDirectionalDerivative="true"/>',
         '  <UnitDefinitions>']
    for u in units:
        exps = " ".join(f'{k}="{e}"' for k, e in UNITS.get(u, {}).items())
        L.append(f'    <Unit name={q(u)}><BaseUnit {exps}/></Unit>' if exps else f'    <Unit name={q(u)}/>')
    L += ['  </UnitDefinitions>',
          '  <LogCategories>',
          '    <Category name="logStatusError" description="errors: bad parameters, calls out of place"/>',
          '    <Category name="logStatusDiscard" description="a step the FMU discards (state unchanged)"/>',
          '  </LogCategories>',
          '  <DefaultExperiment startTime="0"/>',
          '  <ModelVariables>']
    for v in vs:
        k = v["kind"]
        attrs = f'name={q(v["name"])} valueReference="{v["vr"]}" description={q(v["description"])}'
        unit = f' unit={q(v["unit"])}'
        if k in ("state", "output", "energy"):
            L.append(f'    <ScalarVariable {attrs} causality="output" variability="continuous" initial="calculated">'
                     f'<Real{unit}/></ScalarVariable>')
        elif k == "input":
            L.append(f'    <ScalarVariable {attrs} causality="input" variability="continuous">'
                     f'<Real{unit} start="0"/></ScalarVariable>')
        elif k == "counter":
            L.append(f'    <ScalarVariable {attrs} causality="output" variability="discrete" initial="calculated">'
                     f'<Real{unit}/></ScalarVariable>')
        elif k == "derivative":
            L.append(f'    <ScalarVariable {attrs} causality="local" variability="continuous" initial="calculated">'
                     f'<Real{unit} derivative="{by_name[v["of"]]["index"]}"/></ScalarVariable>')
        else:
            p = v["param"]
            lim = f' min="{_c_double(p.min)}"' if p.min is not None else ""
            L.append(f'    <ScalarVariable {attrs} causality="parameter" variability="fixed" initial="exact">'
                     f'<Real{unit} start="{repr(float(p.start))}"{lim}/></ScalarVariable>')
    L.append('  </ModelVariables>')
    L.append('  <ModelStructure>')

    def unknown(name: str, known: set, kind: Optional[str] = None) -> str:
        # dependenciesKind "fixed": linear with a factor fixed after initialization (the
        # parameters); the energies are quadratic ("dependent", the default); InitialUnknowns
        # keep the default
        idx = sorted(by_name[n]["index"] for n in known)
        d = " ".join(str(i) for i in idx)
        kinds = f' dependenciesKind="{" ".join([kind] * len(idx))}"' if kind and idx else ""
        return f'      <Unknown index="{by_name[name]["index"]}" dependencies="{d}"{kinds}/>'

    def kind_of(v: dict) -> Optional[str]:
        return None if v["kind"] == "energy" else "fixed"
    outputs = [v for v in vs if v["kind"] in ("state", "output", "energy", "counter")]
    ders = [v for v in vs if v["kind"] == "derivative"]
    if outputs:
        L.append('    <Outputs>')
        L += [unknown(v["name"], deps[v["name"]][0], kind_of(v)) for v in outputs]
        L.append('    </Outputs>')
    if ders:
        L.append('    <Derivatives>')
        L += [unknown(v["name"], deps[v["name"]][0], "fixed") for v in ders]
        L.append('    </Derivatives>')
    init = sorted(outputs + ders, key=lambda v: v["index"])
    if init:
        L.append('    <InitialUnknowns>')
        L += [unknown(v["name"], deps[v["name"]][1]) for v in init]
        L.append('    </InitialUnknowns>')
    L += ['  </ModelStructure>', '</fmiModelDescription>', '']
    return "\n".join(L)


def guid_of(m: Model) -> str:
    h = hashlib.sha256((repr(m) + SOURCE.read_text()).encode()).hexdigest()
    return "{" + f"{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}" + "}"


def build(name: str, dest) -> Path:
    """Compile benchmark FMU ``name`` (a key of MODELS) into ``dest/<name>.fmu``; return its path."""
    from fmpy import platform, sharedLibraryExtension
    if name not in MODELS:
        raise ConfigError([f"no benchmark FMU named {name!r} (expected one of {', '.join(MODELS)})"])
    m = MODELS[name]
    guid = guid_of(m)
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    cc = c_compiler()
    with tempfile.TemporaryDirectory(prefix="cosim_bench_") as tmp:
        tmp = Path(tmp)
        (tmp / "model.h").write_text(header(m, guid))
        lib = tmp / (name + sharedLibraryExtension)
        cmd = [cc, "-shared", "-fPIC", "-O2", "-std=c99", "-D_DEFAULT_SOURCE", "-Wall", "-Werror",
               "-I", str(fmi_headers()), "-I", str(tmp), str(SOURCE), "-o", str(lib), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise CosimError(f"compiling benchmark FMU {name} failed: {proc.stderr.strip()[-800:]}")
        out = dest / f"{name}.fmu"
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", model_description(m, guid))
            zf.write(lib, f"binaries/{platform}/{lib.name}")
            zf.write(SOURCE, "sources/lti_fmu.c")
            zf.write(tmp / "model.h", "sources/model.h")
    return out


def build_all(dest, names: Optional[Sequence[str]] = None) -> Dict[str, Path]:
    """Build ``names`` (default: every benchmark FMU) into ``dest``."""
    return {n: build(n, dest) for n in (names or MODELS)}
