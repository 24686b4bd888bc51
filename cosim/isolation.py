"""Isolation mode: each FMU instance in a worker process of its own (as libcosim's proxyfmu).

``simulate(..., isolate=True)`` / ``cosim run --isolate``: the master keeps a
:class:`ProxyInstance` per FMU, with the instance API of :class:`cosim.instance.Instance`;
the FMU itself is loaded and called in a child process (``python -c 'import cosim.isolation
as m; m._worker(...)'``) that runs a real ``Instance``. They talk over two pipes, one
length-prefixed pickle frame per request and per reply. One round trip per FMU and step:
``set_inputs`` only computes the inputs, ``step`` sends them with the step and gets the new
outputs back, so the following ``read_outputs`` costs nothing.

What this buys:

- **A crash is a failure, not the end of the master**: a worker killed by a segfault,
  ``abort()``, ``_exit`` or SIGKILL inside an FMI call is reported as one line naming the
  component, the FMI function, the time and how the worker ended (``killed by signal 11
  (SIGSEGV)``); the run ends 'failed' with the rows so far, which ``cosim run`` writes.
- **A watchdog**: ``step_timeout`` (``--step-timeout SECONDS``) bounds every call into a
  worker; a worker that does not answer in time (a hung ``doStep``) is killed and the run
  fails naming the component, the function and the time.
- **Signals honoured while an FMU call runs**: the master waits on the reply in short slices
  and checks the run's stop flag; on a handled signal (SIGTERM, ...) the worker is ended and
  the run stops 'interrupted' with its rows.

The cost is the round trips (``cosim bench --only isolation`` measures it).
"""
from __future__ import annotations

import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import time
from typing import List, Optional, Sequence

from .errors import FmiCallError, _t
from .instance import CALLS, Instance, TerminationRequest
from .signals import Interrupted

_HEAD = struct.Struct("<I")


def _send(fd: int, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    buf = _HEAD.pack(len(data)) + data
    view = memoryview(buf)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def _read_exact(fd: int, n: int) -> Optional[bytes]:
    chunks = []
    while n:
        b = os.read(fd, n)
        if not b:
            return None
        chunks.append(b)
        n -= len(b)
    return b"".join(chunks)


def _recv(fd: int):
    head = _read_exact(fd, _HEAD.size)
    if head is None:
        return None
    data = _read_exact(fd, _HEAD.unpack(head)[0])
    return None if data is None else pickle.loads(data)


def _signal_name(n: int) -> str:
    try:
        return signal.Signals(n).name
    except ValueError:
        return f"signal {n}"


class WorkerGone(Exception):
    pass


class ProxyInstance(Instance):
    """An Instance whose FMU runs in a worker process (see the module's docstring)."""

    def __init__(self, name: str, model, unzipdir: str, step_timeout: Optional[float] = None,
                 stop_flag: Sequence = (), recorded: Optional[list] = None):
        super().__init__(name, model, unzipdir, recorded)
        self.step_timeout = step_timeout
        self.stop_flag = stop_flag
        self.proc: Optional[subprocess.Popen] = None
        self.pending: Optional[list] = None
        self.fresh = False
        self.dead = False
        self.c = None

    # -- the worker
    def _start(self) -> None:
        m_r, w_w = os.pipe()        # master -> worker
        w_r, m_w = os.pipe()        # worker -> master
        code = f"import cosim.isolation as m; m._worker({m_r}, {m_w})"
        env = dict(os.environ)
        root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        self.proc = subprocess.Popen([sys.executable, "-c", code], pass_fds=(m_r, m_w), env=env,
                                     stdin=subprocess.DEVNULL)
        os.close(m_r)
        os.close(m_w)
        self.wfd, self.rfd = w_w, w_r

    def _how_it_ended(self) -> str:
        try:
            rc = self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            rc = self.proc.wait()
        if rc < 0:
            return f"its worker process was killed by signal {-rc} ({_signal_name(-rc)})"
        return f"its worker process exited with code {rc}"

    def _kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self.dead = True

    def _rpc(self, function: str, t: Optional[float], *msg, timeout: Optional[float] = None):
        """Send a request, wait for the reply (in slices, watching the stop flag and the
        watchdog); turn the worker's errors back into FmiCallError / TerminationRequest."""
        at = f" at t={_t(t)}" if t is not None else ""
        if self.dead:
            raise FmiCallError(self.name, function, None, t, prefix=self.prefix,
                               message=f"component {self.name!r}: its worker process is gone")
        try:
            _send(self.wfd, msg)
        except OSError:
            self.dead = True
            raise FmiCallError(self.name, function, None, t, prefix=self.prefix,
                               message=f"component {self.name!r} crashed in {function}{at}: {self._how_it_ended()}")
        limit = timeout if timeout is not None else self.step_timeout
        deadline = time.monotonic() + limit if limit else None
        while True:
            if self.stop_flag:
                self._kill()
                raise Interrupted
            wait = 0.05 if deadline is None else max(0.0, min(0.05, deadline - time.monotonic()))
            try:
                ready, _, _ = select.select([self.rfd], [], [], wait)
            except InterruptedError:
                continue
            if ready:
                break
            if deadline is not None and time.monotonic() >= deadline:
                self._kill()
                raise FmiCallError(self.name, function, None, t, prefix=self.prefix,
                                   message=f"component {self.name!r} did not return from {function}{at} "
                                           f"within {limit:g} s (step timeout); its worker process was stopped")
        reply = _recv(self.rfd)
        if reply is None:
            self.dead = True
            raise FmiCallError(self.name, function, None, t, prefix=self.prefix,
                               message=f"component {self.name!r} crashed in {function}{at}: {self._how_it_ended()}")
        tag, payload, logs = reply
        if logs:
            self.logs.extend(logs)
            self.n_errors += sum(1 for s, _ in logs if s >= 3)
        if tag == "ok":
            return payload
        if tag == "fmierror":
            raise FmiCallError(**payload)
        if tag == "termination_request":
            raise TerminationRequest(*payload)
        raise FmiCallError(self.name, function, None, t, prefix=self.prefix,
                           message=f"component {self.name!r}: its worker failed in {function}{at}: {payload}")

    # -- setup
    def instantiate(self, callbacks=None) -> None:
        import dataclasses
        from . import instance as _instance
        if (self.model.md.generationTool or "").lower().startswith("pythonfmu"):
            _instance.PYTHONFMU_LOADED = True      # the master does not load it, but keep the exit path
        self._start()
        spec = dataclasses.asdict(self.model.spec)
        self._rpc(self.fn["instantiate"], None, "open", self.name, spec, self.unzipdir, self.input_names,
                  self.sources, [v.name for v in self.outputs], self.use_event_mode,
                  timeout=max(120.0, self.step_timeout or 0))
        self.c = True               # an instance exists (for the teardown)

    def _bind(self, f) -> None:     # nothing is called in this process
        pass

    def enter_initialization(self, start: float, stop: float) -> None:
        self._rpc("fmi3EnterInitializationMode" if self.fmi3 else "fmi2EnterInitializationMode", start,
                  "enter_init", start, stop, self.tolerance)

    def set_value(self, var, value) -> None:
        self._rpc(CALLS[self.fmi3]["set_real"], None, "set_value", var.name, value)

    def exit_initialization(self) -> None:
        self.values, self.next_event = self._rpc(self.fn["exit_initialization"], None, "exit_init")
        self.fresh = True

    def terminate(self) -> None:
        if not self.dead:
            self._rpc(self.fn["terminate"], None, "terminate", timeout=30.0)

    def free(self) -> None:
        if self.proc is None:
            return
        if not self.dead:
            try:
                self._rpc("fmi2FreeInstance", None, "free", timeout=30.0)
            except FmiCallError:
                pass
            try:
                os.close(self.wfd)
            except OSError:
                pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self._kill()
        try:
            os.close(self.rfd)
        except OSError:
            pass
        self.proc = None

    def call(self, function: str, *args, t: Optional[float] = None) -> int:
        raise NotImplementedError("raw FMI calls are made in the worker process")

    def termination_time(self) -> Optional[float]:
        return self._rpc("fmi2GetBooleanStatus", None, "termination_time")

    def time_calls(self) -> None:
        rpc = self._rpc

        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return rpc(*a, **k)
            finally:
                self.cost += time.perf_counter() - t0
        self._rpc = timed

    # -- the exchange
    def set_inputs(self, seq, t: Optional[float] = None) -> None:
        if self.sources:
            self.pending = self.source_values(seq)

    def set_real_inputs(self, values, t: Optional[float] = None) -> None:
        self.pending = list(values)

    def set_input_values(self, values, t: Optional[float] = None) -> None:
        self.pending = list(values)

    def step(self, t: float, h: float) -> None:
        pending, self.pending = self.pending, None
        self.values, self.next_event = self._rpc(self.fn["step"], t, "step", pending, t, h, self.no_set_prior)
        self.fresh = True

    def read_outputs(self, t: Optional[float] = None) -> None:
        if self.fresh and self.pending is None:
            return
        pending, self.pending = self.pending, None
        self.values, self.next_event = self._rpc(self.fn["get_real"], t, "read", pending)
        self.fresh = True

    # -- what algorithms add
    def get_state(self, t: Optional[float] = None):
        return self._rpc(self.fn["get_state"], t, "get_state")

    def set_state(self, state, t: Optional[float] = None) -> None:
        self._rpc(self.fn["set_state"], t, "set_state", state)
        self.fresh = False

    def free_state(self, state) -> None:
        if state is not None and not self.dead:
            self._rpc(self.fn["free_state"], None, "free_state", state)

    def _send_pending(self, t: Optional[float]) -> None:
        """The inputs set but not yet sent (they travel with the next step or read), now."""
        if self.pending is not None:
            self._rpc(self.fn["set_real"], t, "set_inputs", self.pending)
            self.pending = None

    def set_input_derivatives(self, order: int, values, t: Optional[float] = None) -> None:
        self._send_pending(t)              # the values first, then their derivatives
        self._rpc(self.fn["set_input_derivatives"], t, "set_input_derivatives", order, list(values))

    def get_output_derivatives(self, order: int, t: Optional[float] = None) -> List[float]:
        return self._rpc(self.fn["get_output_derivatives"], t, "get_output_derivatives", order)

    def directional_derivative(self, outputs, inputs, seed, t: Optional[float] = None) -> List[float]:
        self._send_pending(t)              # at the inputs as set
        return self._rpc(self.fn["directional_derivative"], t, "directional_derivative",
                         list(outputs), list(inputs), list(seed))

    def get_value(self, var):
        return self._rpc(self.fn["get_real"], None, "get_value", var.name)


# ----------------------------------------------------------------------------- the worker

def _worker(rfd: int, wfd: int) -> None:
    """The child's loop: one real Instance, requests in, replies out, until EOF."""
    from .checking import read_model
    from .fmilog import LOG
    from .ssp import ComponentSpec
    inst: Optional[Instance] = None
    states = {}
    sent = [0]

    def new_logs():
        if inst is None:
            return []
        out = [x for x in inst.logs[sent[0]:] if x[0] >= 2]
        sent[0] = len(inst.logs)
        return out

    while True:
        msg = _recv(rfd)
        if msg is None:
            break
        cmd, args = msg[0], msg[1:]
        try:
            if cmd == "open":
                name, spec, unzipdir, in_names, sources, recorded, use_event_mode = args
                problems: List[str] = []
                model = read_model(ComponentSpec(**spec), problems)
                if model is None:
                    raise RuntimeError("; ".join(problems))
                inst = Instance(name, model, unzipdir, [model.vars[n] for n in recorded])
                inst.use_event_mode = use_event_mode
                inst.wire(in_names, [tuple(s) for s in sources])
                cb = LOG.callbacks(inst)
                keep = [cb]       # noqa: F841 - the callbacks must outlive the instance
                inst.instantiate(cb)
                out = None
            elif cmd == "enter_init":
                inst.tolerance = args[2]
                inst.enter_initialization(args[0], args[1])
                out = None
            elif cmd == "set_value":
                inst.set_value(inst.model.vars[args[0]], args[1])
                out = None
            elif cmd == "exit_init":
                inst.exit_initialization()
                inst.read_outputs()
                out = (list(inst.values), inst.next_event)
            elif cmd == "read":
                if args[0] is not None:
                    inst.set_input_values(args[0])
                inst.read_outputs()
                out = (list(inst.values), inst.next_event)
            elif cmd == "set_inputs":
                inst.set_input_values(args[0])
                out = None
            elif cmd == "step":
                values, t, h, nsp = args
                if values is not None:
                    inst.set_input_values(values, t)
                inst.no_set_prior = nsp
                inst.step(t, h)
                inst.read_outputs(t)
                out = (list(inst.values), inst.next_event)
            elif cmd == "get_state":
                s = inst.get_state()
                key = len(states) + 1
                while key in states:
                    key += 1
                states[key] = s
                out = key
            elif cmd == "set_state":
                inst.set_state(states[args[0]])
                out = None
            elif cmd == "free_state":
                inst.free_state(states.pop(args[0], None))
                out = None
            elif cmd == "set_input_derivatives":
                inst.set_input_derivatives(args[0], args[1])
                out = None
            elif cmd == "get_output_derivatives":
                out = list(inst.get_output_derivatives(args[0]))
            elif cmd == "directional_derivative":
                out = list(inst.directional_derivative(*args))
            elif cmd == "get_value":
                out = inst.get_value(inst.model.vars[args[0]])
            elif cmd == "termination_time":
                out = inst.termination_time()
            elif cmd == "terminate":
                inst.terminate()
                out = None
            elif cmd == "free":
                inst.free()
                LOG.release(inst)
                inst.c = None
                _send(wfd, ("ok", None, new_logs()))
                break
            else:
                raise RuntimeError(f"unknown request {cmd!r}")
            _send(wfd, ("ok", out, new_logs()))
        except FmiCallError as exc:
            _send(wfd, ("fmierror", dict(component=exc.component, function=exc.function, status=exc.status,
                                         time=exc.time, detail=exc.detail, message=str(exc)), new_logs()))
        except TerminationRequest as exc:
            _send(wfd, ("termination_request", (exc.component, exc.t, exc.t_end), new_logs()))
        except Exception as exc:  # noqa: BLE001 - reported to the master as this component's failure
            _send(wfd, ("exception", f"{type(exc).__name__}: {exc}", new_logs()))
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)      # no interpreter finalization: pythonfmu's binary may read freed memory there
