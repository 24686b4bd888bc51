"""Write the walking system files (SSP 1.0 .ssd) from one description.

    python -m legsea_tools.ssd          (or: make scenarios)

writes scenarios/walking.ssd (MRAC + Python plant), walking_pid.ssd (the PID
controller swapped in) and walking_native.ssd (the C plant swapped in), and the
long walks of docs/robust.md: walking_long.ssd (the paper's laws, 600 s),
walking_robust.ssd (the recommended robust adaptation, 600 s) and
walking_tracking.ssd (the same with the tracking mode on). The
comparison study writes variants of them (plant parameters off, a disturbance
source on tau_D) into its output folder. The test suite checks that the shipped
files are what this module writes.
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Dict, Mapping, Optional
from xml.sax.saxutils import quoteattr

from . import ROOT

from legsea_core.bridge import COUNTERS
from legsea_core.components import GAIT, MRAC, PID, PLANT, SIGNAL, wires_for

# everything below comes from the component declarations (legsea_core.components)
CONTROLLERS = {"mrac": MRAC.name, "pid": PID.name}
PLANTS = {"python": PLANT.name, "native": "LegSeaPlantNative",   # the C plant mirrors PLANT's variables
          "bridge": "NetworkBridge"}      # the plant on a rig (legsea_core.bridge: PLANT's signals + counters)
_DECL = {"mrac": MRAC, "pid": PID}
CONTROLLER_IN = MRAC.input_names()
# outputs listed as connectors although nothing is wired to them (recorded for the plots)
EXTRA_CONNECTORS = {"controller": ("xm1", "e1")}
# walking_hil.ssd: the bridge's parameters, pointed at `cosim rig`'s default address (docs/hil.md)
BRIDGE_PARAMETERS = {"host": "127.0.0.1", "port": 50510.0, "timeout": 0.0008, "policy": "hold"}


def _connectors(role, component, wires):
    """All inputs of the component, then its outputs that are wired or listed as extra, in declared order."""
    wired = {o for a, o, _, _ in wires if a == role}
    extra = EXTRA_CONNECTORS.get(role, ())
    return ([(s.name, "input") for s in component.inputs]
            + [(s.name, "output") for s in component.outputs if s.name in wired or s.name in extra])


# the recommended robust adaptation and the tracking mode (docs/robust.md), as FMU parameters
from .longwalk_study import RECOMMENDED, TRACKING, fmu_parameters  # noqa: E402
ROBUST = fmu_parameters(RECOMMENDED)
SHIPPED = {"walking.ssd": dict(controller="mrac", plant="python"),
           "walking_pid.ssd": dict(controller="pid", plant="python"),
           "walking_native.ssd": dict(controller="mrac", plant="native"),
           "walking_hil.ssd": dict(controller="mrac", plant="bridge"),
           "walking_long.ssd": dict(controller="mrac", plant="python", stop=600.0),
           "walking_robust.ssd": dict(controller="mrac", plant="python", stop=600.0,
                                      parameters={"controller": dict(ROBUST)}),
           "walking_tracking.ssd": dict(controller="mrac", plant="python", stop=600.0,
                                        parameters={"controller": fmu_parameters(TRACKING)})}


def walking_ssd(controller: str = "mrac", plant: str = "python", fmu_dir: str = "../fmus",
                parameters: Optional[Mapping[str, Mapping[str, float]]] = None,
                disturbance: Optional[Mapping[str, float]] = None, stop: float = 10.0,
                step: float = 1e-3, name: str = "walking") -> str:
    """The .ssd text. ``disturbance``: SignalSource parameters wired to plant.tau_D."""
    params: Dict[str, Dict[str, float]] = {"reference": {"period": 1.0}, "controller": {},
                                           "plant": {"phi0": 0.2}}
    if disturbance is None:
        params["plant"]["tau_D"] = 0.0
    if plant == "bridge":        # the rig holds the plant's parameters (cosim rig: phi0=0.2)
        del params["plant"]["phi0"]
        params["plant"].update(BRIDGE_PARAMETERS)
    for comp, values in (parameters or {}).items():
        params.setdefault(comp, {}).update(values)
    wires = list(wires_for({"reference": GAIT, "controller": _DECL[controller], "plant": PLANT}))
    if disturbance is not None:
        wires.append(("disturbance", "y", "plant", "tau_D"))
    comps = [("reference", GAIT.name, _connectors("reference", GAIT, wires)),
             ("controller", CONTROLLERS[controller], _connectors("controller", _DECL[controller], wires)),
             ("plant", PLANTS[plant], _connectors("plant", PLANT, wires)
              + ([(s.name, "output") for s in COUNTERS] if plant == "bridge" else []))]
    if disturbance is not None:
        comps.append(("disturbance", SIGNAL.name, _connectors("disturbance", SIGNAL, wires)))
        params["disturbance"] = dict(disturbance)
    what = {"mrac": "MRAC back-stepping controller", "pid": "cascade PID controller"}[controller]
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           f"<!-- Written by legsea_tools.ssd ({name}): gait reference -> {what} <-> leg + SEA plant "
           f"({ {'native': 'C', 'bridge': 'on a rig, through NetworkBridge: run `cosim rig` first'}.get(plant, 'Python')}).",
           "     FMU sources are relative to this file; build them with `cosim build`. -->",
           f'<ssd:SystemStructureDescription version="1.0" name={quoteattr(name)}',
           '    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"',
           '    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"',
           '    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"',
           '    xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"',
           '    xmlns:cosim="urn:cosim">',
           f"  <ssd:System name={quoteattr(name)}>", "    <ssd:Elements>"]
    for cname, fmu, connectors in comps:
        out.append(f'      <ssd:Component name="{cname}" type="application/x-fmu-sharedlibrary" '
                   f'source="{fmu_dir}/{fmu}.fmu">')
        out.append("        <ssd:Connectors>")
        out += [f'          <ssd:Connector name="{c}" kind="{k}"><ssc:Real/></ssd:Connector>' for c, k in connectors]
        out.append("        </ssd:Connectors>")
        values = params.get(cname) or {}
        if values:
            out += ["        <ssd:ParameterBindings>", "          <ssd:ParameterBinding>",
                    "            <ssd:ParameterValues>",
                    f'              <ssv:ParameterSet version="1.0" name="{cname}">',
                    "                <ssv:Parameters>"]
            out += [f'                  <ssv:Parameter name="{p}"><ssv:String value={quoteattr(v)}/></ssv:Parameter>'
                    if isinstance(v, str) else
                    f'                  <ssv:Parameter name="{p}"><ssv:Real value="{float(v)!r}"/></ssv:Parameter>'
                    for p, v in values.items()]
            out += ["                </ssv:Parameters>", "              </ssv:ParameterSet>",
                    "            </ssd:ParameterValues>", "          </ssd:ParameterBinding>",
                    "        </ssd:ParameterBindings>"]
        out.append("      </ssd:Component>")
    out += ["    </ssd:Elements>", "    <ssd:Connections>"]
    out += [f'      <ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" endConnector="{d}"/>'
            for a, b, c, d in wires]
    out += ["    </ssd:Connections>", "  </ssd:System>",
            f'  <ssd:DefaultExperiment startTime="0.0" stopTime="{float(stop)!r}">',
            "    <ssd:Annotations>",
            '      <ssc:Annotation type="org.cosim.master">',
            f'        <cosim:Settings stepSize="{float(step)!r}" algorithm="gauss-seidel"/>',
            "      </ssc:Annotation>",
            "      <!-- the same step for libcosim (Open Simulation Platform), which steps FMUs as a Jacobi master.",
            "           libcosim's reader needs the osp namespace declared on the root element. -->",
            '      <ssc:Annotation type="com.opensimulationplatform">',
            "        <osp:Algorithm>",
            f'          <osp:FixedStepAlgorithm baseStepSize="{float(step)!r}"/>',
            "        </osp:Algorithm>",
            "      </ssc:Annotation>",
            "    </ssd:Annotations>",
            "  </ssd:DefaultExperiment>",
            "</ssd:SystemStructureDescription>"]
    return "\n".join(out) + "\n"


def main() -> int:
    for fname, kw in SHIPPED.items():
        path = ROOT / "scenarios" / fname
        path.write_text(walking_ssd(name=Path(fname).stem, **kw))
        print(f"wrote {path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
