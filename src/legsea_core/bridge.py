"""NetworkBridge: the declaration of an FMU that stands for a remote plant (HIL; docs/hil.md).

Declared like the other components (legsea_core.components), so ComponentSlave registers
its parameters, inputs and outputs. Its inputs and outputs are the plant's (``PLANT``),
plus two counters, so it replaces the plant in the walking loop by name
(scenarios/walking_hil.ssd). The I/O itself (UDP) is not here -- this layer is
``math`` only -- but in the FMU's slave (src/bridge_fmu): the state is the last sample
received and the counters; ``step`` here only holds it (what the slave does when a
reply is lost and the policy is ``hold``).

One-step delay: the rig answers the inputs sent at t_k with its outputs measured at
t_k (before it applies them), so the bridge's outputs at t_k+1 are the plant's at t_k.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Sequence

from .component import Component, ParameterGroup, Signal
from .components import PLANT
from .errors import ParameterError
from .params import _Validated, _meta

POLICIES = ("hold", "fail")
COUNTERS = (Signal("lost_packets", "1", "steps whose reply did not arrive within the timeout"),
            Signal("late_packets", "1", "replies that arrived after their step's timeout (discarded)"))


@dataclass(frozen=True)
class BridgeParams(_Validated):
    host: str = field(default="127.0.0.1", metadata=_meta("", "IPv4 address of the remote endpoint (rig)"))
    port: int = field(default=50510, metadata=_meta("", "UDP port of the remote endpoint", variability="fixed"))
    timeout: float = field(default=0.0008, metadata=_meta("s", "how long a step waits for its reply"))
    connect_timeout: float = field(default=2.0, metadata=_meta("s", "how long initialization waits for "
                                                                "the rig's welcome", variability="fixed"))
    policy: str = field(default="hold", metadata=_meta("", "lost reply: hold (keep the last sample and "
                                                       "count it) or fail (the step fails)"))
    inputs: str = field(default=",".join(PLANT.input_names()),
                        metadata=_meta("", "comma list: the inputs sent each step, in this order"))
    outputs: str = field(default=",".join(PLANT.output_names()),
                         metadata=_meta("", "comma list: the outputs the rig sends back, in this order"))

    def __post_init__(self):
        problems = []
        if not self.host.strip():
            problems.append("`host` must be an IPv4 address, got ''")
        port = self.port
        if isinstance(port, bool) or not isinstance(port, (int, float)) or port != port \
                or port in (float("inf"), float("-inf")) or port != int(port) or not 1 <= port <= 65535:
            problems.append(f"`port` must be a whole number in 1..65535, got {port!r}")
        else:
            object.__setattr__(self, "port", int(port))    # an Integer; a whole float from Python is taken
        for name in ("timeout", "connect_timeout"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0 and v == v):
                problems.append(f"`{name}` must be a positive number [s], got {v!r}")
        if self.policy not in POLICIES:
            problems.append(f"`policy` must be one of {', '.join(POLICIES)}, got {self.policy!r}")
        for name, declared in (("inputs", PLANT.input_names()), ("outputs", PLANT.output_names())):
            got = split(getattr(self, name))
            if sorted(got) != sorted(declared) or len(set(got)) != len(got):
                problems.append(f"`{name}` must list each of {', '.join(declared)} once (any order), "
                                f"got {getattr(self, name)!r}")
        if problems:
            raise ParameterError("; ".join(problems))


def split(names: str) -> List[str]:
    return [n.strip() for n in names.split(",") if n.strip()]


def initial_state(p: BridgeParams, t0: float) -> List[float]:
    """[outputs in declared order..., lost, late]; outputs 0 until the rig's welcome."""
    return [0.0] * len(PLANT.outputs) + [0.0, 0.0]


def with_sample(p: BridgeParams, state: Sequence[float], values: Sequence[float]) -> List[float]:
    """The state with a received sample (``values`` in the order of ``p.outputs``)."""
    order = {n: i for i, n in enumerate(split(p.outputs))}
    return [float(values[order[s.name]]) for s in PLANT.outputs] + list(state[-2:])


def sent(p: BridgeParams, u: Sequence[float]) -> List[float]:
    """The inputs (declared order) in the order of ``p.inputs``."""
    idx = {s.name: i for i, s in enumerate(PLANT.inputs)}
    return [float(u[idx[n]]) for n in split(p.inputs)]


BRIDGE = Component(
    name="NetworkBridge",
    description="The plant on a remote endpoint (hardware in the loop): inputs sent each step over UDP, "
                "outputs what comes back, one step late (docs/hil.md).",
    parameters=(ParameterGroup(BridgeParams),),
    inputs=PLANT.inputs, outputs=PLANT.outputs + COUNTERS, feedthrough={},
    constants=lambda p: p, initial_state=initial_state,
    evaluate=lambda p, s, u, h: (tuple(s), None),
    step=lambda p, s, u, t, h, aux: list(s))
