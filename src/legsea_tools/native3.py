"""Build the FMI 3.0 C FMU fmus/fmi3/LegSeaPlantNative.fmu.

The same model source as the FMI 2.0 C plant (legsea_tools.native): the small FMI 3.0 layer
src/plant_fmu/legsea_plant_native_fmi3.c #includes src/plant_fmu/legsea_plant_native.c
(the FMI 2.0 functions renamed legsea2_fmi2..., so no FMI 2.0 host can bind them) and maps the
FMI 3.0 API onto it. The modelDescription.xml is that of the pythonfmu3 FMU
fmi3/LegSeaPlant.fmu (the same declaration: `time` is value reference 0, every declared variable
its FMI 2.0 value reference + 1) with the model identifier, instantiation token and generation
tool changed; the build checks it against the declaration. The C header is native.header's.
Kept apart from legsea_tools.native so the FMI 2.0 C FMUs' digests, GUIDs and bytes do not change.
"""
from __future__ import annotations

import hashlib
import uuid
import zipfile
from pathlib import Path
from typing import Dict, List

from . import native, resources
from .native import COMMON, NAME, NATIVES, NativeBuildError, _component, declared_variables, header


FMI3_SOURCES: Dict[str, str] = {"LegSeaPlantNative": "src/plant_fmu/legsea_plant_native_fmi3.c"}


def model_description3(python_md: bytes, token: str, name: str = NAME) -> bytes:
    from lxml import etree
    root = etree.fromstring(python_md)
    root.set("modelName", name)
    root.set("instantiationToken", token)
    root.set("generationTool", "legsea cosim build (C source compiled with the machine's C compiler)")
    root.set("description", NATIVES[name].description + " FMI 3.0 build of the same C source.")
    cs = root.find("CoSimulation")
    cs.set("modelIdentifier", name)
    cs.set("needsExecutionTool", "false")
    cs.set("canGetAndSetFMUState", "true")
    cs.set("canSerializeFMUState", "true")
    if name in native.DIRECTIONAL:
        cs.set("providesDirectionalDerivatives", "true")
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def _variables3(md_xml: bytes) -> List[Dict[str, str]]:
    from lxml import etree
    root = etree.fromstring(md_xml)
    out = []
    for sv in root.find("ModelVariables"):
        if sv.tag != "Float64":
            raise NativeBuildError(f"variable {sv.get('name')!r} is {sv.tag}; this C FMU handles Float64 only")
        out.append({"name": sv.get("name"), "vr": int(sv.get("valueReference")), "causality": sv.get("causality")})
    return out


def build3(python_fmu3: Path, dest: Path, digest: str, name: str = NAME) -> Path:
    """Build the FMI 3.0 C FMU ``name`` (a key of FMI3_SOURCES) into ``dest`` (fmus/fmi3)."""
    native.check_platform()
    nat = NATIVES[name]
    source3 = resources.source(FMI3_SOURCES[name])
    source = resources.source(nat.source)
    common = [resources.source(c) for c in COMMON]
    with zipfile.ZipFile(python_fmu3) as zf:
        py_md = zf.read("modelDescription.xml")
    token = str(uuid.uuid5(uuid.NAMESPACE_URL, f"urn:legsea:fmi3:{name}:{digest}"))
    md = model_description3(py_md, token, name)
    declared = declared_variables(_component(nat.component), strings=False)
    in_md = _variables3(md)
    want = [("time", 0, "independent")] + [(v["name"], v["vr"] + 1, v["causality"]) for v in declared]
    if want != [(v["name"], v["vr"], v["causality"]) for v in in_md]:
        raise NativeBuildError(f"fmi3/{nat.base}.fmu's variables differ from the declaration; rebuild it")
    hdr = header(declared, token, nat.base, nat.generic)
    return native.compile_and_zip(name, md, nat.header, hdr, source3, [source3, source, *common],
                                  [common[0].parent, source.parent], "x86_64-linux", dest)


def source_digest3(python3_digest: str, name: str = NAME) -> str:
    h = hashlib.sha256(b"fmi3\0" + python3_digest.encode())
    h.update(resources.source(FMI3_SOURCES[name]).read_bytes())
    h.update(resources.source(NATIVES[name].source).read_bytes())
    for c in COMMON:
        h.update(resources.source(c).read_bytes())
    h.update(Path(__file__).read_bytes())
    h.update(Path(native.__file__).read_bytes())
    return h.hexdigest()
