"""``cosim rig``: a stand-in for hardware -- the plant FMU served over the bridge protocol.

It does what a rig does for the NetworkBridge FMU (docs/hil.md), in its own process, on
127.0.0.1 by default (``--port 50510``): on HELLO it checks the signal names, resets the
plant (instantiates it with its parameters at the start time) and answers WELCOME with
its outputs; on STEP k it answers at once with the outputs it has *now* (at t_k: the
measurement), then applies the inputs and advances its model by h, and then waits for
its own wall clock to reach the model time (stepping in real time, its clock started by
the first STEP). So the bridge sees the plant one communication step late.

``--drop-every N`` (a TEST/DIAGNOSTIC option) does not answer every Nth STEP, as if the
reply were lost on the wire (the model still steps). ``--no-pacing`` (diagnostic) steps as
fast as STEPs come. A real rig implements the protocol in legsea_bridge_link's docstring.
"""
from __future__ import annotations

import importlib.util
import signal
import socket
import sys
import time
from typing import Dict, List, Optional

from . import resources

#: the plant's parameters of scenarios/walking.ssd (legsea_tools.ssd.walking_ssd), the rig's default
WALKING_PLANT = {"phi0": 0.2}


def link_module():
    """The bridge protocol module bundled in the NetworkBridge FMU (one source for both ends)."""
    name = "legsea_bridge_link"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, resources.source("src/bridge_fmu/legsea_bridge_link.py"))
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


# a bridge that sent nothing for this long [s] (killed without its BYE) no longer holds the rig
BUSY = 2.0


class _Log:
    """The served instance's FMU log (cosim's router): its error messages."""
    fmi3, name = False, "rig"

    def __init__(self):
        self.errors: List[str] = []

    def logger(self, env, instance, status, category, message) -> None:
        if status >= 3:
            self.errors.append(" ".join((message or b"").decode("utf-8", "replace").split()))


class Plant:
    """The served FMU (fmpy), reset on every HELLO."""

    def __init__(self, fmu: str, values: Dict[str, float]):
        import tempfile
        from fmpy import extract, read_model_description
        self.fmu = None
        try:
            self.md = read_model_description(fmu)
        except Exception as exc:  # noqa: BLE001 - fmpy raises plain exceptions on unreadable FMUs
            raise ValueError(f"{fmu}: not a readable FMU: {' '.join(str(exc).split())}") from None
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.values = dict(values)
        unknown = [k for k in self.values if k not in self.vars]
        if unknown:
            raise ValueError(f"{fmu} has no variable(s) {', '.join(unknown)}")
        # extracted last, and removed again if that fails: an error path leaves no cosim_rig_* folder
        self.dir = tempfile.mkdtemp(prefix="cosim_rig_")
        try:
            extract(fmu, self.dir)
        except BaseException as exc:
            self.remove_files()
            if isinstance(exc, Exception):
                raise ValueError(f"{fmu}: cannot be unzipped: {exc}") from None
            raise

    def reset(self, inputs: List[str], outputs: List[str], t0: float) -> List[float]:
        from fmpy.fmi2 import FMU2Slave
        bad = [n for n in inputs if self.vars.get(n) is None or self.vars[n].causality != "input"]
        bad += [n for n in outputs if self.vars.get(n) is None or self.vars[n].causality != "output"]
        if bad:
            raise ValueError(f"the rig's {self.md.modelName} has no such input/output: {', '.join(bad)}")
        from cosim.fmilog import LOG
        self.close()
        log = self._log = _Log()
        self._callbacks = LOG.callbacks(log)       # kept alive with the instance
        f = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                      modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="rig")
        try:
            f.instantiate(callbacks=self._callbacks, loggingOn=True)
            self.fmu, self.t = f, t0
            f.setupExperiment(startTime=t0)
            f.enterInitializationMode()
            for k, v in self.values.items():
                f.setReal([self.vars[k].valueReference], [float(v)])
            f.exitInitializationMode()
            self.in_vr = [self.vars[n].valueReference for n in inputs]
            self.out_vr = [self.vars[n].valueReference for n in outputs]
            y = self.outputs()
        except Exception as exc:  # noqa: BLE001 - fmpy raises plain exceptions for failed calls
            self.close()
            raise ValueError(f"the rig's {self.md.modelName} refuses its values: "
                             f"{log.errors[-1] if log.errors else exc}") from None
        if log.errors:            # logged an error, yet returned ok (pythonfmu's slaves)
            self.close()
            raise ValueError(f"the rig's {self.md.modelName} refuses its values: {log.errors[-1]}")
        return y

    def check(self) -> None:
        """Instantiate and initialize the plant once with the values (before serving): a value it
        refuses is the rig's start-up error, not a crash at the first step of a run."""
        names = [v.name for v in self.md.modelVariables]
        self.reset([n for n in names if self.vars[n].causality == "input"],
                   [n for n in names if self.vars[n].causality == "output"], 0.0)
        self.close()

    def outputs(self) -> List[float]:
        return list(self.fmu.getReal(self.out_vr))

    def step(self, u: List[float], h: float) -> None:
        self.fmu.setReal(self.in_vr, u)
        self.fmu.doStep(self.t, h)
        self.t += h

    def last_error(self) -> str:
        log = getattr(self, "_log", None)
        return log.errors[-1] if log is not None and log.errors else ""

    def remove_files(self) -> None:
        import shutil
        shutil.rmtree(self.dir, ignore_errors=True)

    def close(self) -> None:
        if self.fmu is not None:
            try:
                self.fmu.terminate()
            except Exception:  # noqa: BLE001 - best effort
                pass
            try:
                self.fmu.freeInstance()
            except Exception:  # noqa: BLE001 - best effort
                pass
            self.fmu = None
        log = getattr(self, "_log", None)
        if log is not None:
            from cosim.fmilog import LOG
            LOG.release(log)


def serve(fmu: str, host: str = "127.0.0.1", port: int = 50510, values: Optional[Dict[str, float]] = None,
          drop_every: int = 0, pacing: bool = True, log=print) -> int:
    L = link_module()
    plant = Plant(fmu, {**WALKING_PLANT, **(values or {})})
    try:
        plant.check()
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((host, port))
        except BaseException:
            sock.close()
            raise
    except BaseException:
        plant.remove_files()          # a port in use, a bad address: no cosim_rig_* left behind
        raise
    sock.settimeout(0.25)
    stop = []
    from cosim.signals import _handled     # SIGINT, SIGTERM, SIGHUP (the terminal closed), ...
    for s in _handled():
        signal.signal(s, lambda *a: stop.append(1))
    log(f"cosim rig: serving {plant.md.modelName} on udp {host}:{sock.getsockname()[1]}"
        + (f" (dropping every {drop_every}th reply: test option)" if drop_every else ""))
    sys.stdout.flush()
    served = dropped = 0
    peer, w0, t0, seen = None, None, 0.0, 0.0
    try:
        while not stop:
            try:
                data, addr = sock.recvfrom(L.MAX_DATAGRAM)
            except socket.timeout:
                continue
            except OSError:
                continue
            try:
                kind, seq, t, h, body = L.unpack(data)
            except L.ProtocolError:
                continue
            if kind == L.HELLO:
                if peer is not None and addr != peer and time.monotonic() - seen < BUSY:
                    # another bridge is being served: taking the plant from it would leave that
                    # run with held samples and nothing but a count of lost replies
                    sock.sendto(L.pack(L.REFUSE, 0, text=f"the rig is serving another bridge ({peer[0]}:{peer[1]}); "
                                       "start another rig (--port) for a second run"), addr)
                    continue
                try:
                    ins, outs = L.parse_hello(body)
                    y = plant.reset(ins, outs, t)
                except (ValueError, L.ProtocolError) as exc:     # (reset turns the FMU's failures into ValueError)
                    sock.sendto(L.pack(L.REFUSE, 0, text=str(exc)), addr)
                    continue
                peer, w0, t0, seen = addr, None, t, time.monotonic()
                sock.sendto(L.pack(L.WELCOME, 0, t, 0.0, y), addr)
            elif kind == L.STEP and addr == peer and plant.fmu is not None:
                seen = time.monotonic()
                if w0 is None:
                    w0 = time.perf_counter()
                try:             # the reply first (its latency is the bridge's timeout), then the step
                    if not (drop_every and seq % drop_every == 0):
                        sock.sendto(L.pack(L.SAMPLE, seq, plant.t, 0.0, plant.outputs()), addr)
                    else:
                        dropped += 1
                    plant.step(body, h)
                except Exception as exc:  # noqa: BLE001 - the plant failed (fmpy's exception): end this run
                    log(f"cosim rig: the plant failed at t={round(plant.t, 12)!r}: "
                        f"{plant.last_error() or ' '.join(str(exc).split())}; no more replies to {addr[0]}:{addr[1]} "
                        "until its next HELLO")
                    plant.close()
                    peer = None
                    continue
                served += 1
                if pacing:
                    wait = w0 + (plant.t - t0) - time.perf_counter()
                    if wait > 0:
                        time.sleep(wait)
            elif kind == L.BYE and addr == peer:
                plant.close()
                peer = None
    finally:
        plant.close()
        plant.remove_files()
        sock.close()
        log(f"cosim rig: stopped after {served} steps ({dropped} replies dropped)")
    return 0
