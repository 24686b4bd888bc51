"""Build the C FMUs: LegSeaPlantNative, MracBacksteppingControllerNative, GaitReferenceNative, SignalSourceNative.

Each is compiled with the machine's C compiler from its C source (``NATIVES``) and the shared
headers in ``src/native_common`` (the one C geometry kernel ``legsea_sea_kernel.h``; the FMI
layer ``legsea_native_fmi.h`` of all four, the C counterpart of legsea_fmi.ComponentSlave; the
model part ``legsea_source_fmi.h`` of the two sources, gait and signal). Their variables are those of the pythonfmu FMU they mirror by
construction: the modelDescription.xml is that FMU's with the model identifier, GUID and
generation tool changed, and the C header of value references, names and start values
(``<model>_vars.h``) is generated from the component's declaration (legsea_core.components,
the same one the Python FMU's variables come from; the build checks that the two agree).
NaN start values (derived parameters) are written as ``NAN``. Each FMU carries ``sources/``
(the C file and the headers) and a ``linux64`` binary.
"""
from __future__ import annotations

import hashlib
import json
import math
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List

from . import resources


@dataclass(frozen=True)
class Native:
    base: str          # the pythonfmu FMU it mirrors
    component: str     # its declaration in legsea_core.components
    source: str        # checkout-relative C file
    header: str        # generated header name
    generic: bool      # its header has the String tables and VAR_NAMES legsea_native_fmi.h uses
    description: str


NATIVES: Dict[str, Native] = {
    "LegSeaPlantNative": Native(
        "LegSeaPlant", "PLANT", "src/plant_fmu/legsea_plant_native.c", "legsea_plant_native_vars.h", True,
        "Humanoid lower limb driven by a linear series elastic actuator, in C: the same model, variables and "
        "state handling as the pythonfmu FMU LegSeaPlant (Eqs. (1)-(32) of Luu et al.). No Python needed."),
    "MracBacksteppingControllerNative": Native(
        "MracBacksteppingController", "MRAC", "src/controller_fmu/legsea_mrac_native.c",
        "legsea_mrac_native_vars.h", True,
        "MRAC with back-stepping for the SEA-driven leg, in C: the same laws, options (robust adaptation, "
        "tracking mode), variables and state handling as the pythonfmu FMU MracBacksteppingController "
        "(Eqs. (33)-(58) of Luu et al.). No Python needed."),
    "GaitReferenceNative": Native(
        "GaitReference", "GAIT", "src/reference_fmu/legsea_gait_native.c", "legsea_gait_native_vars.h", True,
        "Gait reference (Fourier fit of normative hip flexion), in C: the same variables as the pythonfmu FMU "
        "GaitReference; a table_file is refused (Fourier fit only). No Python needed."),
    "SignalSourceNative": Native(
        "SignalSource", "SIGNAL", "src/signal_fmu/legsea_signal_native.c", "legsea_signal_native_vars.h", True,
        "Test signal (offset + step + sine; the disturbance of the walking systems), in C: the same variables "
        "as the pythonfmu FMU SignalSource. No Python needed."),
}
# the C FMUs whose fmi2GetDirectionalDerivative gives the outputs' derivatives with respect to the
# inputs (exact: zero for the plant, complex step for the controller; docs/interop.md)
DIRECTIONAL = ("LegSeaPlantNative", "MracBacksteppingControllerNative")
# headers a C FMU includes besides COMMON (shipped in its sources/, part of its digest)
EXTRA = {"MracBacksteppingControllerNative": ("src/controller_fmu/legsea_mrac_eval.h",)}
COMMON = ("src/native_common/legsea_sea_kernel.h", "src/native_common/legsea_native_fmi.h",
          "src/native_common/legsea_source_fmi.h")

# the plant's names, kept for callers of the first version
NAME = "LegSeaPlantNative"
SOURCE = resources.source(NATIVES[NAME].source)
HEADER = NATIVES[NAME].header


class NativeBuildError(RuntimeError):
    pass


def _variables(md_xml: bytes) -> List[Dict[str, str]]:
    from lxml import etree
    root = etree.fromstring(md_xml)
    out = []
    for sv in root.find("ModelVariables"):
        typ = sv.find("Real")
        kind = "Real"
        if typ is None:
            typ, kind = sv.find("String"), "String"
        if typ is None:
            raise NativeBuildError(f"variable {sv.get('name')!r} is neither Real nor String; the C FMUs "
                                   "handle Real and String only")
        out.append({"name": sv.get("name"), "vr": int(sv.get("valueReference")), "kind": kind,
                    "causality": sv.get("causality"), "variability": sv.get("variability") or "",
                    "start": typ.get("start")})
    return out


def _component(name: str):
    from legsea_core import components
    return getattr(components, name)


def declared_variables(component=None, strings: bool = False) -> List[Dict[str, str]]:
    """The variables of a component's FMU in value-reference order, from its declaration."""
    if component is None:
        component = _component("PLANT")
    out = []
    for v in component.variables():
        if v.kind not in (("Real", "String") if strings else ("Real",)):
            raise NativeBuildError(f"variable {v.name!r} is {v.kind}; this C FMU handles "
                                   f"{'Real and String' if strings else 'Real'} parameters only")
        out.append({"name": v.name, "kind": v.kind, "causality": "parameter", "variability": v.variability,
                    "start": v.start})
    out += [{"name": s.name, "kind": "Real", "causality": "input", "variability": "continuous", "start": 0.0}
            for s in component.inputs]
    out += [{"name": s.name, "kind": "Real", "causality": "output", "variability": "continuous", "start": None}
            for s in component.outputs]
    for i, v in enumerate(out):
        v["vr"] = i
    return out


def _c_double(value) -> str:
    x = float(value)
    return "NAN" if math.isnan(x) else repr(x)


def _c_ident(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch == "_" else "_" for ch in name)


def header(variables: List[Dict[str, str]], guid: str, model: str = "LegSeaPlant", generic: bool = False) -> str:
    vrs = [v["vr"] for v in variables]
    if vrs != list(range(len(vrs))):
        raise NativeBuildError("value references must be 0..N-1 in order")
    kinds = [v["causality"] for v in variables]
    n_par = kinds.count("parameter")
    if kinds[:n_par] != ["parameter"] * n_par or any(k not in ("parameter", "input", "output") for k in kinds):
        raise NativeBuildError("expected parameters first, then inputs and outputs")
    guard = _c_ident(model).upper() + ("_NATIVE_VARS_H" if not generic else "_C_VARS_H")
    if not generic:
        guard = "LEGSEA_PLANT_NATIVE_VARS_H"
    lines = [f"/* generated by legsea_tools.native from the declaration of {model}: do not edit */",
             f"#ifndef {guard}", f"#define {guard}",
             f'#define MODEL_GUID "{guid}"', f"#define N_VARS {len(variables)}",
             f"#define LAST_PARAMETER_VR {n_par - 1}"]
    outs = [v["vr"] for v in variables if v["causality"] == "output"]
    lines.append(f"#define N_OUTPUTS {len(outs)}")
    lines.append("enum {")
    lines += [f"    VR_{_c_ident(v['name'])} = {v['vr']}," for v in variables]
    lines.append("};")
    is_str = [v.get("kind") == "String" for v in variables]
    starts = ["0.0" if s or v["start"] is None else _c_double(v["start"]) for v, s in zip(variables, is_str)]
    lines.append("static const double START_VALUES[N_VARS] = {" + ", ".join(starts) + "};")
    lines.append("static const int OUTPUT_VRS[N_OUTPUTS] = {" + ", ".join(map(str, outs)) + "};")
    lines.append("static const int IS_OUTPUT[N_VARS] = {"
                 + ", ".join("1" if v["causality"] == "output" else "0" for v in variables) + "};")
    lines.append("static const int IS_FIXED[N_VARS] = {"
                 + ", ".join("1" if v["variability"] == "fixed" else "0" for v in variables) + "};")
    if generic:
        lines.append("static const int IS_STRING[N_VARS] = {" + ", ".join("1" if s else "0" for s in is_str) + "};")
        lines.append("static const char *const STRING_START[N_VARS] = {"
                     + ", ".join(json.dumps(str(v["start"])) if s else "0" for v, s in zip(variables, is_str)) + "};")
        lines.append("#define VAR_NAMES {" + ", ".join(json.dumps(v["name"]) for v in variables) + "}")
    lines.append("#endif")
    return "\n".join(lines) + "\n"


def model_description(python_md: bytes, guid: str, name: str = NAME) -> bytes:
    from lxml import etree
    root = etree.fromstring(python_md)
    root.set("modelName", name)
    root.set("guid", guid)
    root.set("generationTool", "legsea cosim build (C source compiled with the machine's C compiler)")
    root.set("description", NATIVES[name].description)
    cs = root.find("CoSimulation")
    cs.set("modelIdentifier", name)
    cs.set("needsExecutionTool", "false")
    cs.set("canGetAndSetFMUstate", "true")
    cs.set("canSerializeFMUstate", "true")
    cs.set("canNotUseMemoryManagementFunctions", "true")
    if name in DIRECTIONAL:
        cs.set("providesDirectionalDerivative", "true")
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


# how every C FMU is compiled (a shared library exporting the FMI functions, warnings are errors)
CFLAGS = ("-shared", "-fPIC", "-O2", "-std=c99", "-D_DEFAULT_SOURCE", "-Wall", "-Werror", "-fvisibility=default")


def check_platform() -> None:
    from fmpy import platform as plat
    if plat != "linux64":
        raise NativeBuildError(f"the native FMUs are built for linux64 only (this is {plat})")


def compile_and_zip(name: str, md: bytes, hdr_name: str, hdr: str, main: Path, sources: List[Path],
                    includes: List[Path], binaries: str, dest: Path) -> Path:
    """Compile ``main`` (with the generated header ``hdr_name`` and ``includes``) into
    ``dest/<name>.fmu``: its modelDescription.xml, ``binaries/<binaries>/<name>.so``, every file of
    ``sources`` and the header under ``sources/``, docs/fmu as ``documentation/``."""
    from cosim.chost import compile_c, fmi_headers
    with tempfile.TemporaryDirectory(prefix="legsea_native_") as tmp:
        tmp = Path(tmp)
        (tmp / hdr_name).write_text(hdr)
        so = compile_c([main], tmp / f"{name}.so", flags=CFLAGS, includes=[fmi_headers(), tmp, *includes],
                       libs=["-lm"], error=NativeBuildError)
        dest.mkdir(parents=True, exist_ok=True)
        out = dest / f"{name}.fmu"
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", md)
            zf.write(so, f"binaries/{binaries}/{name}.so")
            for f in sources:
                zf.write(f, f"sources/{f.name}")
            zf.writestr(f"sources/{hdr_name}", hdr)
            docs = resources.source("docs/fmu")
            for f in sorted(docs.rglob("*")) if docs.is_dir() else []:
                if f.is_file():
                    zf.write(f, f"documentation/{f.relative_to(docs)}")
    return out


def build(python_fmu: Path, dest: Path, digest: str, name: str = NAME) -> Path:
    """Build the C FMU ``name`` (a key of NATIVES) next to the pythonfmu FMU it mirrors."""
    check_platform()
    nat = NATIVES[name]
    source = resources.source(nat.source)
    common = [resources.source(c) for c in COMMON]
    with zipfile.ZipFile(python_fmu) as zf:
        py_md = zf.read("modelDescription.xml")
    guid = str(uuid.uuid5(uuid.NAMESPACE_URL, f"urn:legsea:{name}:{digest}"))
    md = model_description(py_md, guid, name)
    declared = declared_variables(_component(nat.component), strings=nat.generic)
    in_md = _variables(md)
    key = lambda vs: [(v["name"], v["vr"], v["causality"]) for v in vs]
    if key(declared) != key(in_md):
        raise NativeBuildError(f"{nat.base}.fmu's variables differ from the declaration; rebuild it")
    hdr = header(declared, guid, nat.base, nat.generic)
    extra = [resources.source(x) for x in EXTRA.get(name, ())]
    return compile_and_zip(name, md, nat.header, hdr, source, [source, *extra, *common], [common[0].parent],
                           "linux64", dest)


def source_digest(python_digest: str, name: str = NAME) -> str:
    h = hashlib.sha256(python_digest.encode())
    h.update(resources.source(NATIVES[name].source).read_bytes())
    for c in (*EXTRA.get(name, ()), *COMMON):
        h.update(resources.source(c).read_bytes())
    h.update(Path(__file__).read_bytes())
    return h.hexdigest()
