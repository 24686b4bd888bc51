"""The floors of ``cosim bench``: do-nothing FMUs with the walking system's input/output widths.

Four pythonfmu FMUs and four C FMUs whose inputs and outputs are those of the gait reference,
the MRAC controller, the plant and the disturbance source (same names, from the declarations), whose doStep does nothing
and whose outputs stay 0; wired exactly as scenarios/walking.ssd (the same generator, other FMU
sources). Running them in the same master measures what the FMI crossing and the master cost
without any model math: the floor the default and the all-native systems are measured against.
The C floors use the same FMI layer as the C controller and gait (src/native_common).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import uuid
import zipfile
from pathlib import Path
from typing import Dict, List, Tuple

from legsea_core.components import GAIT, MRAC, PLANT, SIGNAL

# role -> (floor name, the one parameter the walking .ssd binds (or a dummy), the declaration)
ROLES = {"reference": ("FloorReference", "period", GAIT), "controller": ("FloorController", "k1", MRAC),
         "plant": ("FloorPlant", "phi0", PLANT), "disturbance": ("FloorSignal", "offset", SIGNAL)}
SHIPPED = {"reference": "GaitReference", "controller": "MracBacksteppingController", "plant": "LegSeaPlant",
           "disturbance": "SignalSource"}

_SLAVE = '''from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class {name}(Fmi2Slave):
    """Does nothing: {n_in} inputs, {n_out} outputs (always 0), one parameter."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.{param} = 0.0
        self.register_variable(Real("{param}", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.u = [0.0] * {n_in}
        self.y = [0.0] * {n_out}
        for i, n in enumerate({ins!r}):
            self.register_variable(Real(n, causality=Fmi2Causality.input, getter=lambda i=i: self.u[i],
                                        setter=lambda x, i=i: self.u.__setitem__(i, x)))
        for i, n in enumerate({outs!r}):
            self.register_variable(Real(n, causality=Fmi2Causality.output, getter=lambda i=i: self.y[i]))

    def do_step(self, current_time, step_size):
        return True
'''

_C = '''/* a do-nothing FMU of the bench floor: outputs stay 0 */
#include <stddef.h>
#include "{header}"
#define STRLEN 8
typedef struct {{ int unused; }} model_t;
static const char *model_configure(const double *v, char str[][STRLEN], model_t *m, char *err, size_t n) {{
    (void)v; (void)str; (void)m; (void)err; (void)n; return NULL; }}
static void model_initial_state(model_t *m, const double *v, double t0) {{ (void)m; (void)v; (void)t0; }}
static void model_outputs(const model_t *m, const double *v, double h, double *y) {{
    (void)m; (void)v; (void)h; for (int i = 0; i < N_OUTPUTS; i++) y[i] = 0.0; }}
static const char *model_step(model_t *m, const double *v, double t, double h, char *err, size_t n) {{
    (void)m; (void)v; (void)t; (void)h; (void)err; (void)n; return NULL; }}
static void model_latch(model_t *m, const double *v) {{ (void)m; (void)v; }}
static double model_sample_interval(const model_t *m) {{ (void)m; return 0.0; }}
#include "legsea_native_fmi.h"
'''


def _names(decl) -> Tuple[List[str], List[str]]:
    return [s.name for s in decl.inputs], [s.name for s in decl.outputs]


def build_python_floor(folder: Path) -> Dict[str, Path]:
    """The four do-nothing pythonfmu FMUs in ``folder`` (built in a child, as `cosim build` does)."""
    out = {}
    for role, (name, param, decl) in ROLES.items():
        ins, outs = _names(decl)
        script = folder / f"legsea_floor_{role}_slave.py"      # unique module names (pythonfmu #228)
        script.write_text(_SLAVE.format(name=name, param=param, n_in=len(ins), n_out=len(outs), ins=ins, outs=outs))
        code = ("import sys; from pythonfmu.builder import FmuBuilder; "
                "FmuBuilder.build_FMU(sys.argv[1], dest=sys.argv[2])")
        proc = subprocess.run([sys.executable, "-c", code, str(script), str(folder)], capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"building the floor {name} failed: {proc.stderr.strip()[-500:]}")
        out[role] = _no_feedthrough(folder / f"{name}.fmu")
    return out


def _no_feedthrough(fmu: Path) -> Path:
    """Declare the outputs independent of the inputs (pythonfmu writes no ``dependencies``, which
    means "depends on every input"), as the C floor and the walking FMUs' non-feedthrough outputs do."""
    import re
    with zipfile.ZipFile(fmu) as zf:
        items = {n: zf.read(n) for n in zf.namelist()}
    md = items["modelDescription.xml"].decode()
    outs = re.search(r"<Outputs>(.*?)</Outputs>", md, re.S)
    if outs:
        fixed = re.sub(r'<Unknown index="(\d+)"\s*/>', r'<Unknown index="\1" dependencies=""/>', outs.group(1))
        md = md[:outs.start(1)] + fixed + md[outs.end(1):]
    items["modelDescription.xml"] = md.encode()
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        for n, data in items.items():
            zf.writestr(n, data)
    return fmu


def _md(name: str, guid: str, variables: List[dict]) -> str:
    rows = []
    for v in variables:
        if v["causality"] == "parameter":
            rows.append(f'<ScalarVariable name="{v["name"]}" valueReference="{v["vr"]}" causality="parameter" '
                        'variability="tunable"><Real start="0.0"/></ScalarVariable>')
        elif v["causality"] == "input":
            rows.append(f'<ScalarVariable name="{v["name"]}" valueReference="{v["vr"]}" causality="input" '
                        'variability="continuous"><Real start="0.0"/></ScalarVariable>')
        else:
            rows.append(f'<ScalarVariable name="{v["name"]}" valueReference="{v["vr"]}" causality="output" '
                        'variability="continuous" initial="calculated"><Real/></ScalarVariable>')
    outs = [i + 1 for i, v in enumerate(variables) if v["causality"] == "output"]
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{guid}" '
            'generationTool="legsea cosim bench (floor)" numberOfEventIndicators="0">\n'
            f'<CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize="true" '
            'canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true"/>\n'
            '<ModelVariables>\n' + "\n".join(rows) + '\n</ModelVariables>\n<ModelStructure><Outputs>'
            + "".join(f'<Unknown index="{i}" dependencies=""/>' for i in outs) + '</Outputs><InitialUnknowns>'
            + "".join(f'<Unknown index="{i}"/>' for i in outs) + '</InitialUnknowns></ModelStructure>\n'
            '</fmiModelDescription>\n')


def build_c_floor(folder: Path) -> Dict[str, Path]:
    """The four do-nothing C FMUs in ``folder``, on the C FMUs' FMI layer."""
    import fmpy
    from fmpy import platform as plat
    from . import native, resources
    if plat != "linux64":
        raise RuntimeError("the C floor is built for linux64 only")
    cc = os.environ.get("CC") or "cc"
    out = {}
    for role, (name, param, decl) in ROLES.items():
        cname = name + "C"
        ins, outs = _names(decl)
        variables = ([{"name": param, "kind": "Real", "causality": "parameter", "variability": "tunable", "start": 0.0}]
                     + [{"name": n, "kind": "Real", "causality": "input", "variability": "continuous", "start": 0.0}
                        for n in ins]
                     + [{"name": n, "kind": "Real", "causality": "output", "variability": "continuous", "start": None}
                        for n in outs])
        for i, v in enumerate(variables):
            v["vr"] = i
        guid = str(uuid.uuid4())
        hdr = f"{cname}_vars.h"
        (folder / hdr).write_text(native.header(variables, guid, cname, generic=True))
        src = folder / f"{cname}.c"
        src.write_text(_C.format(header=hdr))
        so = folder / f"{cname}.so"
        cmd = [cc, "-shared", "-fPIC", "-O2", "-std=c99", "-D_DEFAULT_SOURCE", "-Wall", "-Werror",
               "-I", str(Path(fmpy.__file__).parent / "c-code"), "-I", str(folder),
               "-I", str(resources.source(native.COMMON[0]).parent), str(src), "-o", str(so), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"compiling the floor {cname} failed: {proc.stderr.strip()[-500:]}")
        fmu = folder / f"{cname}.fmu"
        with zipfile.ZipFile(fmu, "w") as zf:
            zf.writestr("modelDescription.xml", _md(cname, guid, variables))
            zf.write(so, f"binaries/linux64/{cname}.so")
        out[role] = fmu
    return out


def floor_ssd(fmus: Dict[str, Path], path: Path) -> Path:
    """scenarios/walking.ssd's text (the same generator) with the floor FMUs as sources."""
    from .ssd import walking_ssd
    text = walking_ssd(name="walking_floor")
    for role, fmu in fmus.items():
        old = f'source="../fmus/{SHIPPED[role]}.fmu"'
        assert old in text, old
        text = text.replace(old, f"source={json.dumps(str(fmu))}")
    path.write_text(text)
    return path
