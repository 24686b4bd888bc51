"""Write the walking system files (SSP 1.0 .ssd) from one description.

    python -m legsea_tools.ssd          (or: make scenarios)

writes scenarios/walking.ssd (MRAC + Python plant), walking_pid.ssd (the PID
controller swapped in), walking_native.ssd (all native: the C gait reference, C controller,
C plant and C disturbance source) and walking_native_plant.ssd (only the C plant swapped in), and the
long walks of docs/robust.md: walking_long.ssd (the paper's laws, 600 s),
walking_robust.ssd (the recommended robust adaptation, 600 s) and
walking_tracking.ssd (the same with the tracking mode on), walking_fmi3.ssd (walking.ssd
with the FMI 3.0 builds of the same FMUs, fmus/fmi3/), and walking_bindings.ssd
(parameter bindings that differ from the FMUs' defaults: damping, start angle, gait
period; the cross-tool test of bindings), walking_hil.ssd (the plant on a rig behind the
NetworkBridge FMU) and walking_delayed.ssd (its simulated counterpart: walking.ssd with the
plant's outputs through a SampleDelay, docs/hil.md). The comparison study writes variants of them
(plant parameters off, a disturbance) into its output folder. The test suite checks
that the shipped files are what this module writes.

Every system has a ``disturbance`` component (a SignalSource, y = 0 unless its
parameters say otherwise) wired to plant.tau_D: every input of the plant is connected,
so a tool that does not apply parameter bindings, or that wires an unconnected input
anyway (fmpy's ``simulate_ssp``), runs it unchanged, and a disturbance is a parameter
set of that component. Each file carries the step in three annotations: ours
(``org.cosim.master``, in DefaultExperiment), libcosim's (``com.opensimulationplatform``,
in DefaultExperiment) and OMSimulator's (``org.openmodelica``, on the ssd:System: its
``oms:SimulationInformation`` / ``oms:FixedStepMaster`` is what gives OMSimulator the
system's type; docs/interop.md cites its source).
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Dict, Mapping, Optional
from xml.sax.saxutils import quoteattr

from . import ROOT

from legsea_core.bridge import COUNTERS
from legsea_core.components import DELAY, GAIT, MRAC, PID, PLANT, SENSOR, SIGNAL, wires_for

# everything below comes from the component declarations (legsea_core.components)
# the C FMUs (legsea_tools.native) mirror their declaration's variables
CONTROLLERS = {"mrac": MRAC.name, "pid": PID.name, "mrac_native": "MracBacksteppingControllerNative"}
PLANTS = {"python": PLANT.name, "native": "LegSeaPlantNative",
          "bridge": "NetworkBridge"}      # the plant on a rig (legsea_core.bridge: PLANT's signals + counters)
REFERENCES = {"python": GAIT.name, "native": "GaitReferenceNative"}
SIGNALS = {"python": SIGNAL.name, "native": "SignalSourceNative"}
_DECL = {"mrac": MRAC, "pid": PID, "mrac_native": MRAC}
CONTROLLER_IN = MRAC.input_names()
# outputs listed as connectors although nothing is wired to them (recorded for the plots)
EXTRA_CONNECTORS = {"controller": ("xm1", "e1")}
# the disturbance source on plant.tau_D, part of every system (module docstring)
DISTURBANCE_WIRE = ("disturbance", "y", "plant", "tau_D")

# OMSimulator's SSP 1.0 vendor annotation (src/OMSimulatorLib/ssd/Tags.cpp, Model.cpp getSystemType,
# SystemWC.cpp importFromSSD_SimulationInformation): element names are matched literally with
# their prefixes ("ssc:Annotation", "oms:Annotations", "oms:SimulationInformation",
# "oms:FixedStepMaster"); "oms-ma" is its fixed-step master's name.
OMS_ANNOTATION_TYPE = "org.openmodelica"
OMS_NS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
OMS_MASTER = "oms-ma"
OMS_TOLERANCE = 1e-4      # OMSimulator's default; a fixed-step master does not use it
# walking_hil.ssd: the bridge's parameters, pointed at `cosim rig`'s default address (docs/hil.md)
BRIDGE_PARAMETERS = {"host": "127.0.0.1", "port": 50510, "timeout": 0.0008, "policy": "hold"}
# walking_delayed.ssd: the SampleDelay between the plant and what reads it, stepped right after the
# plant, so that after doStep k it holds the plant's outputs at t_k -- the NetworkBridge's behind
# `cosim rig` (docs/hil.md, "The exact simulated counterpart"); the order is written in the file
DELAY_ORDER = ("reference", "disturbance", "plant", "delay", "controller")


def _ssv_value(v) -> str:
    """The ssv element of a bound value: String for str, Integer for int (the Integer
    parameters of the declarations: the bridge's ``port``), else Real."""
    if isinstance(v, str):
        return f"<ssv:String value={quoteattr(v)}/>"
    if isinstance(v, int) and not isinstance(v, bool):
        return f'<ssv:Integer value="{v}"/>'
    return f'<ssv:Real value="{float(v)!r}"/>'


def _connectors(role, component, wires):
    """All inputs of the component, then its outputs that are wired or listed as extra, in declared order."""
    wired = {o for a, o, _, _ in wires if a == role}
    extra = EXTRA_CONNECTORS.get(role, ())
    return ([(s.name, "input") for s in component.inputs]
            + [(s.name, "output") for s in component.outputs if s.name in wired or s.name in extra])


# the recommended robust adaptation and the tracking mode (docs/robust.md), as FMU parameters
from .longwalk_study import RECOMMENDED, TRACKING, fmu_parameters  # noqa: E402
ROBUST = fmu_parameters(RECOMMENDED)
# the step between two communication points: a master that accumulates time (fmpy's SSP runner,
# time += h) and one that counts steps switch at the same step
BINDINGS = {"plant": {"D": 0.8, "phi0": 0.3}, "reference": {"period": 1.25},
            "disturbance": {"step_height": 0.1, "step_time": 2.0005}}
# walking_noisy.ssd's sensor (legsea_core.sensor; the middle level of legsea_tools.noise_study)
NOISY = {"seed": 1.0, "sigma_phi": 1e-4, "sigma_phi_dot": 1e-3, "sigma_tau": 1e-3, "encoder_counts": 16384.0}
SHIPPED = {"walking.ssd": dict(controller="mrac", plant="python"),
           "walking_pid.ssd": dict(controller="pid", plant="python"),
           "walking_native.ssd": dict(controller="mrac_native", plant="native", reference="native"),
           "walking_native_plant.ssd": dict(controller="mrac", plant="native"),
           "walking_hil.ssd": dict(controller="mrac", plant="bridge"),
           # the simulated counterpart of walking_hil.ssd against `cosim rig` (docs/hil.md)
           "walking_delayed.ssd": dict(controller="mrac", plant="python", delay=True),
           "walking_long.ssd": dict(controller="mrac", plant="python", stop=600.0),
           "walking_robust.ssd": dict(controller="mrac", plant="python", stop=600.0,
                                      parameters={"controller": dict(ROBUST)}),
           "walking_tracking.ssd": dict(controller="mrac", plant="python", stop=600.0,
                                        parameters={"controller": fmu_parameters(TRACKING)}),
           # bindings that differ from the FMUs' defaults (D = 0.5, phi0 = 0.2, period = 1.0, no disturbance)
           "walking_bindings.ssd": dict(controller="mrac", plant="python", stop=4.0,
                                        parameters=BINDINGS),
           # the controller reads phi, phi', tau_SEA, tau_SEA' through the NoisySensor (docs/robust.md,
           # "Measurement noise"): an encoder of 2^14 counts and noise of the study's middle level
           "walking_noisy.ssd": dict(controller="mrac", plant="python", sensor=True,
                                     parameters={"sensor": dict(NOISY)}),
           # the FMI 3.0 builds (pythonfmu3, legsea_fmi3) of walking.ssd's FMUs
           "walking_fmi3.ssd": dict(controller="mrac", plant="python", fmi=3)}


def walking_ssd(controller: str = "mrac", plant: str = "python", fmu_dir: str = "../fmus",
                parameters: Optional[Mapping[str, Mapping[str, float]]] = None,
                disturbance: Optional[Mapping[str, float]] = None, stop: float = 10.0,
                step: float = 1e-3, name: str = "walking", reference: str = "python", fmi: int = 2,
                delay: bool = False, sensor: bool = False) -> str:
    """The .ssd text. ``disturbance``: parameters of the SignalSource wired to plant.tau_D
    (None: its defaults, y = 0). ``reference``/``plant`` 'native' and controller 'mrac_native'
    take the C FMUs; with all three native the disturbance source is the C one too.
    ``fmi=3``: the FMI 3.0 builds of the Python FMUs, in ``fmu_dir``/fmi3. ``delay``: every
    plant output passes through a SampleDelay (instance ``delay``, stepped right after the
    plant: ``DELAY_ORDER``) before whatever reads it -- walking_delayed.ssd. ``sensor``: the
    controller reads phi, phi_dot, tau_sea, tau_sea_dot through a NoisySensor (instance ``sensor``;
    it has direct feedthrough, so the master steps it between the plant and the controller) --
    walking_noisy.ssd."""
    if fmi not in (2, 3) or (fmi == 3 and "native" in (plant, reference, controller)):
        raise ValueError(f"fmi must be 2, or 3 with the Python FMUs only; got fmi={fmi!r}")
    if fmi == 3:
        fmu_dir = f"{fmu_dir}/fmi3"
    params: Dict[str, Dict[str, float]] = {"reference": {"period": 1.0}, "controller": {},
                                           "plant": {"phi0": 0.2}, "disturbance": dict(disturbance or {})}
    if plant == "bridge":        # the rig holds the plant's parameters (cosim rig: phi0=0.2)
        del params["plant"]["phi0"]
        params["plant"].update(BRIDGE_PARAMETERS)
    for comp, values in (parameters or {}).items():
        params.setdefault(comp, {}).update(values)
    wires = _wires(controller, plant, fmi, delay, sensor)
    native = reference == "native" and plant == "native" and controller.endswith("_native")
    comps = [("reference", REFERENCES[reference], _connectors("reference", GAIT, wires)),
             ("controller", CONTROLLERS[controller], _connectors("controller", _DECL[controller], wires)),
             ("plant", PLANTS[plant], _connectors("plant", PLANT, wires)
              + ([(s.name, "output") for s in COUNTERS] if plant == "bridge" else [])),
             ("disturbance", SIGNALS["native" if native else "python"], _connectors("disturbance", SIGNAL, wires))]
    if delay:
        comps.insert(3, ("delay", DELAY.name, _connectors("delay", DELAY, wires)))
    if sensor:
        comps.insert(3, ("sensor", SENSOR.name, _connectors("sensor", SENSOR, wires)))
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           f"<!-- Written by legsea_tools.ssd ({name}): gait reference -> {_what(controller)} <-> leg + SEA plant "
           f"({_language(controller, plant, reference, fmi, delay, sensor, native)}).",
           "     FMU sources are relative to this file; build them with `cosim build`. -->",
           f'<ssd:SystemStructureDescription version="1.0" name={quoteattr(name)}',
           '    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"',
           '    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"',
           '    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"',
           '    xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"',
           f'    xmlns:oms="{OMS_NS}"',
           '    xmlns:cosim="urn:cosim">',
           f"  <ssd:System name={quoteattr(name)}>", "    <ssd:Elements>"]
    for cname, fmu, connectors in comps:
        out += _component_xml(cname, f"{fmu_dir}/{fmu}.fmu", connectors, params.get(cname) or {})
    out += ["    </ssd:Elements>", "    <ssd:Connections>"]
    out += [f'      <ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" endConnector="{d}"/>'
            for a, b, c, d in wires]
    out += ["    </ssd:Connections>"] + oms_annotation(step) + ["  </ssd:System>"] + _experiment_xml(stop, step, delay)
    out.append("</ssd:SystemStructureDescription>")
    return "\n".join(out) + "\n"


def _wires(controller: str, plant: str, fmi: int, delay: bool, sensor: bool) -> list:
    """The connections (start element, connector, end element, connector): the loop's, the
    disturbance's, and those the delay or the sensor put between the plant and its readers."""
    wires = list(wires_for({"reference": GAIT, "controller": _DECL[controller], "plant": PLANT}))
    wires.append(DISTURBANCE_WIRE)
    if delay:
        if plant != "python" or fmi != 2:
            raise ValueError(f"delay=True takes the Python FMI 2 plant; got plant={plant!r}, fmi={fmi!r}")
        # the delay's outputs have the plant's names: every wire from the plant now starts at the delay
        wires = [("delay", o, b, i) if a == "plant" else (a, o, b, i) for a, o, b, i in wires]
        wires += [("plant", s.name, "delay", f"{s.name}_in") for s in PLANT.outputs]
    if sensor:
        if delay:
            raise ValueError("sensor=True and delay=True cannot be combined")
        sensed = SENSOR.output_names()
        wires = [("sensor", o, b, i) if a == "plant" and o in sensed else (a, o, b, i) for a, o, b, i in wires]
        wires += [("plant", o, "sensor", f"{o}_in") for o in sensed]
    return wires


def _what(controller: str) -> str:
    return {"mrac": "MRAC back-stepping controller", "pid": "cascade PID controller",
            "mrac_native": "MRAC back-stepping controller"}[controller]


def _language(controller: str, plant: str, reference: str, fmi: int, delay: bool, sensor: bool, native: bool) -> str:
    """What the file's header comment says the FMUs are written in (or run on)."""
    if reference == "native" or controller.endswith("_native"):
        return ", ".join(f"{role} in {'C' if c else 'Python'}" for role, c in
                         (("reference", reference == "native"), ("controller", controller.endswith("_native")),
                          ("plant", plant == "native"), ("disturbance", native)))
    if fmi == 3:
        return "Python, FMI 3.0"
    if sensor:
        return "Python; the controller measures the plant through NoisySensor"
    if delay:
        return "Python; its outputs one step late through SampleDelay, like walking_hil.ssd's rig"
    return {"native": "C", "bridge": "on a rig, through NetworkBridge: run `cosim rig` first"}.get(plant, "Python")


def _component_xml(cname: str, source: str, connectors, values: Mapping[str, object]) -> list:
    """One ssd:Component: its connectors and, where given, its parameter values (``_ssv_value``)."""
    out = [f'      <ssd:Component name="{cname}" type="application/x-fmu-sharedlibrary" source="{source}">',
           "        <ssd:Connectors>"]
    out += [f'          <ssd:Connector name="{c}" kind="{k}"><ssc:Real/></ssd:Connector>' for c, k in connectors]
    out.append("        </ssd:Connectors>")
    if values:
        out += ["        <ssd:ParameterBindings>", "          <ssd:ParameterBinding>",
                "            <ssd:ParameterValues>",
                f'              <ssv:ParameterSet version="1.0" name="{cname}">',
                "                <ssv:Parameters>"]
        out += [f'                  <ssv:Parameter name="{p}">{_ssv_value(v)}</ssv:Parameter>'
                for p, v in values.items()]
        out += ["                </ssv:Parameters>", "              </ssv:ParameterSet>",
                "            </ssd:ParameterValues>", "          </ssd:ParameterBinding>",
                "        </ssd:ParameterBindings>"]
    out.append("      </ssd:Component>")
    return out


def _experiment_xml(stop: float, step: float, delay: bool) -> list:
    """The DefaultExperiment with the step for this master and for libcosim."""
    return [f'  <ssd:DefaultExperiment startTime="0.0" stopTime="{float(stop)!r}">',
            "    <ssd:Annotations>",
            '      <ssc:Annotation type="org.cosim.master">',
            f'        <cosim:Settings stepSize="{float(step)!r}" algorithm="gauss-seidel"'
            + (f' order="{",".join(DELAY_ORDER)}"' if delay else "") + "/>",
            "      </ssc:Annotation>",
            "      <!-- the same step for libcosim (Open Simulation Platform), which steps FMUs as a Jacobi master.",
            "           libcosim's reader needs the osp namespace declared on the root element. -->",
            '      <ssc:Annotation type="com.opensimulationplatform">',
            "        <osp:Algorithm>",
            f'          <osp:FixedStepAlgorithm baseStepSize="{float(step)!r}"/>',
            "        </osp:Algorithm>",
            "      </ssc:Annotation>",
            "    </ssd:Annotations>",
            "  </ssd:DefaultExperiment>"]


def oms_annotation(step: float, indent: str = "    ") -> list:
    """OMSimulator's system annotation (lines, last child of ssd:System): without it OMSimulator
    cannot tell the system's type and rejects the file ("Unable to add System")."""
    return [f"{indent}<!-- OMSimulator takes the system's type (a weakly coupled, fixed-step master) and its",
            f"{indent}     step from its own annotation; names as its reader matches them (with prefixes). -->",
            f"{indent}<ssd:Annotations>",
            f'{indent}  <ssc:Annotation type="{OMS_ANNOTATION_TYPE}">',
            f"{indent}    <oms:Annotations>",
            f"{indent}      <oms:SimulationInformation>",
            f'{indent}        <oms:FixedStepMaster description="{OMS_MASTER}" stepSize="{float(step)!r}" '
            f'absoluteTolerance="{OMS_TOLERANCE!r}" relativeTolerance="{OMS_TOLERANCE!r}"/>',
            f"{indent}      </oms:SimulationInformation>",
            f"{indent}    </oms:Annotations>",
            f"{indent}  </ssc:Annotation>",
            f"{indent}</ssd:Annotations>"]


def main() -> int:
    for fname, kw in SHIPPED.items():
        path = ROOT / "scenarios" / fname
        path.write_text(walking_ssd(name=Path(fname).stem, **kw))
        print(f"wrote {path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
