"""NetworkBridge FMU: the plant on a remote endpoint over UDP (docs/hil.md).

Variables from the declaration (legsea_core.bridge.BRIDGE); the I/O is in the bundled
legsea_bridge_link. The handshake (the rig's outputs at the start time) is made at the first
read of an output in initialization mode, so those outputs are the rig's start state already
there (a controller initialized from them computes its first command from it, not from
zeros), or else when initialization ends; each do_step sends the inputs and takes the reply
as the outputs. A reply
that does not arrive within ``timeout``: ``policy=hold`` keeps the last sample and
counts it in ``lost_packets``; ``policy=fail`` fails the step (fmi2Discard, logged).
"""
import legsea_fmi

legsea_fmi.use_bundle(__file__)   # this FMU's own copies, even after another FMU's (legsea_fmi)

from legsea_core import bridge as _bridge  # noqa: E402
from legsea_core.bridge import BRIDGE  # noqa: E402
from legsea_fmi import ComponentSlave  # noqa: E402

import legsea_bridge_link as _link  # noqa: E402


class NetworkBridge(ComponentSlave):
    component = BRIDGE

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._net = None
        self._net_params = None
        self._seq = 0

    def _connect(self):
        """The handshake with the parameters in force; the welcome's values become the outputs."""
        p = self.constants_
        if self._net is not None:          # parameters changed after an earlier handshake
            self._net.close()
            self._net = None
        try:
            net = _link.Link(p.host, int(p.port), p.timeout, p.connect_timeout)
            y0 = net.hello(_bridge.split(p.inputs), _bridge.split(p.outputs), self.time)
        except _link.LinkError as exc:
            self._fail(str(exc))
            return
        self._net, self._net_params = net, p
        self.state = _bridge.with_sample(p, self.state, y0)
        self._ev = None

    # the lifecycle hooks of legsea_fmi's contract (legsea_fmi.common): the FMI calls stay the base class's

    def _on_output(self):
        # in initialization mode the outputs are the rig's at the start time: handshake at the first read
        if not self._initialized and self._net is None and self.error is None:
            if self._params_changed:
                self._apply_parameters()
            if self.error is None:
                self._connect()

    def _on_initialized(self):
        if self.error is not None:
            return
        if self._net is None or self._net_params is not self.constants_:
            self._connect()

    def _step_component(self, current_time, step_size):
        """The step after the base class's checks (parameters applied, no error): send the
        inputs, take the reply as the outputs."""
        if self._net is None:
            self._log_error(f"{self.instance_name}: cannot step at t={round(current_time, 12)!r}: not connected")
            return False
        p, net = self.constants_, self._net
        self._seq += 1
        y = net.step(self._seq, current_time, step_size, _bridge.sent(p, self._u))
        state = self.state if y is None else _bridge.with_sample(p, self.state, y)
        self.state = state[:-2] + [float(net.lost), float(net.late)]
        self.time = current_time + step_size
        self._evaluate(step_size)
        if y is None and p.policy == "fail":
            self._fail(f"no reply from {p.host}:{int(p.port)} to step {self._seq} (t={round(current_time, 12)!r}) "
                       f"within {p.timeout:g} s (policy fail)")
            return False
        return True

    def _on_terminate(self):
        if self._net is not None:
            self._net.close()
            self._net = None
