"""The benchmark FMUs' declarations: each an affine LTI subsystem
x' = A x + B u + b0, y = C x + D u + d0, e = 1/2 [x;u]^T Q [x;u], with its variables, units,
parameters and the matrices as arithmetic expressions of the parameters (valid C and Python).
``cosim.benchmarks`` generates the C header and the modelDescription from them."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

CALLS = "n_doStep"        # the diagnostic output every benchmark FMU has (doStep calls)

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
