"""Coupling benchmarks: small linear FMUs whose coupled systems have analytic solutions.

Each benchmark FMU is an affine linear time-invariant subsystem (``lti_fmu.c``)

    x' = A x + B u + b0,   y = C x + D u + d0,   e = 1/2 [x;u]^T Q [x;u]

declared once in ``cosim.benchmarks.models`` (``MODELS``: variables, units, parameters, the
matrices as arithmetic expressions of the parameters). From the declaration come the C header ``model.h`` that the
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
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple
from xml.sax.saxutils import quoteattr

from ..chost import c_compiler, fmi_headers
from ..errors import ConfigError, CosimError
from .models import (CALLS, MODELS, UNITS, Energy, Model, Output, Param, Var,  # noqa: F401
                     _DERIVATIVE_UNIT)

SOURCE = Path(__file__).with_name("lti_fmu.c")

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
    if not cc:
        raise ConfigError(["no C compiler found to build the benchmark FMUs (set CC, or install gcc)"])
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


def build_all(dest, names: Optional[Sequence[str]] = None, workers: int = 2) -> Dict[str, Path]:
    """Build ``names`` (default: every benchmark FMU) into ``dest``, ``workers`` compilers at a time."""
    from concurrent.futures import ThreadPoolExecutor
    names = list(names or MODELS)
    for n in names:
        if n not in MODELS:
            raise ConfigError([f"no benchmark FMU named {n!r} (expected one of {', '.join(MODELS)})"])
    with ThreadPoolExecutor(max(1, int(workers))) as pool:
        return dict(zip(names, pool.map(lambda n: build(n, dest), names)))
