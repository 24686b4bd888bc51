"""legsea_fmi.derivatives: an FMU instance's directional derivatives, for any FMI version (layer 2, no physics).

pythonfmu 0.7's and pythonfmu3 0.3.4's binaries answer fmi2GetDirectionalDerivative /
fmi3GetDirectionalDerivative with an error; the self-loading shim (src/pyshim) intercepts the
call and calls the instance's ``legsea_directional_derivative``
(:class:`legsea_fmi.common.ComponentInstance`), which is :func:`directional_derivative`. The
derivatives themselves are the declaration's ``directional``
(:class:`legsea_core.component.Component`); this module maps value references to the
declaration's input and output indices and words the refusals as the C FMUs do
(src/native_common/legsea_native_fmi.h).
"""
from __future__ import annotations

from typing import List, Sequence, Union

__all__ = ["directional_derivative"]


def directional_derivative(inst, unknowns: Sequence[int], knowns: Sequence[int],
                           seed: Sequence[float]) -> Union[List[float], str]:
    """d(unknowns)/d(knowns) . seed of the instance ``inst`` at its current point (its state, its
    inputs as set, the sample interval its outputs use: the evaluation GetReal serves, in
    initialization mode and after), one float per unknown; or a str, the one log line saying why
    not: no ``directional`` in the declaration, a known that is not an input, an unknown that is
    not an output, an instance stopped by an error. Never raises (the shim's C calls it)."""
    name = inst.instance_name
    decl = inst.component
    if decl.directional is None:
        return f"{name}: directional derivatives are not provided"
    du = [0.0] * len(decl.inputs)
    for vr, dv in zip(knowns, seed):
        i = inst._vr_in.get(vr)
        if i is None:
            return f"{name}: directional derivatives are with respect to inputs; value reference {vr} is not an input"
        du[i] += float(dv)
    rows = []
    for vr in unknowns:
        i = inst._vr_out.get(vr)
        if i is None:
            return f"{name}: directional derivatives are of outputs; value reference {vr} is not an output"
        rows.append(i)
    try:
        if inst._params_changed:
            inst._apply_parameters()
        if inst.error is not None:
            return f"{name}: no directional derivatives: {inst.error}"
        dy = decl.directional(inst.constants_, inst.state, inst._u, decl.sample_interval(inst.state), du)
        return [float(dy[i]) for i in rows]
    except Exception as exc:      # never into the C layer
        return f"{name}: directional derivatives failed: {exc}"
