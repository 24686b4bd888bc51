"""The NetworkBridge's wire protocol and its UDP client (standard library only; docs/hil.md).

Bundled in the NetworkBridge FMU's resources/; ``cosim rig`` (legsea_tools.rig) serves
the same protocol. Every datagram is a 28-byte little-endian header and a payload:

    magic  4s  b"LSEA"
    version B  1
    kind    B  HELLO=1 WELCOME=2 REFUSE=3 STEP=4 SAMPLE=5 BYE=6
    count   H  number of float64 values in the payload (0 for a text payload)
    seq     I  sequence number: 0 for HELLO/WELCOME/REFUSE, k+1 for the step from t_k
    t       d  time [s]: HELLO the start time; STEP t_k; SAMPLE the rig's time of the values
    h       d  STEP: the step size [s]; otherwise 0

    payload: count float64 (STEP: the inputs, SAMPLE/WELCOME: the outputs) or, for
             HELLO and REFUSE (count 0), UTF-8 text.

HELLO's text is ``inputs=a,b;outputs=x,y,z``: the rig checks the names, resets its
model to the start time and answers WELCOME with its outputs at the start, or REFUSE
with a reason. A STEP is answered by one SAMPLE with the same seq.
"""
from __future__ import annotations

import socket
import struct
import time
from typing import List, Optional, Sequence, Tuple

MAGIC, VERSION = b"LSEA", 1
HELLO, WELCOME, REFUSE, STEP, SAMPLE, BYE = 1, 2, 3, 4, 5, 6
HEADER = struct.Struct("<4sBBHIdd")
MAX_DATAGRAM = 65507


class ProtocolError(ValueError):
    pass


class LinkError(RuntimeError):
    pass


def pack(kind: int, seq: int, t: float = 0.0, h: float = 0.0, values: Sequence[float] = (),
         text: Optional[str] = None) -> bytes:
    if text is not None:
        return HEADER.pack(MAGIC, VERSION, kind, 0, seq, t, h) + text.encode("utf-8")
    n = len(values)
    return HEADER.pack(MAGIC, VERSION, kind, n, seq, t, h) + struct.pack(f"<{n}d", *values)


def unpack(data: bytes) -> Tuple[int, int, float, float, object]:
    """(kind, seq, t, h, values or text); ProtocolError for anything else."""
    if len(data) < HEADER.size:
        raise ProtocolError(f"datagram of {len(data)} bytes, shorter than the {HEADER.size}-byte header")
    magic, version, kind, n, seq, t, h = HEADER.unpack_from(data)
    if magic != MAGIC or version != VERSION:
        raise ProtocolError(f"not a legsea bridge datagram (magic {magic!r}, version {version})")
    body = data[HEADER.size:]
    if n == 0 and kind in (HELLO, REFUSE):
        return kind, seq, t, h, body.decode("utf-8", "replace")
    if len(body) != 8 * n:
        raise ProtocolError(f"payload of {len(body)} bytes for {n} float64 values")
    return kind, seq, t, h, list(struct.unpack(f"<{n}d", body))


def hello_text(inputs: Sequence[str], outputs: Sequence[str]) -> str:
    return f"inputs={','.join(inputs)};outputs={','.join(outputs)}"


def parse_hello(text: str) -> Tuple[List[str], List[str]]:
    parts = dict(p.split("=", 1) for p in text.split(";") if "=" in p)
    if set(parts) != {"inputs", "outputs"}:
        raise ProtocolError(f"HELLO must say inputs=...;outputs=..., got {text!r}")
    return ([n for n in parts["inputs"].split(",") if n], [n for n in parts["outputs"].split(",") if n])


class Link:
    """The bridge's end: a connected UDP socket to (host, port)."""

    def __init__(self, host: str, port: int, timeout: float, connect_timeout: float):
        self.address = (host, int(port))
        self.timeout, self.connect_timeout = float(timeout), float(connect_timeout)
        self.lost = 0
        self.late = 0
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.connect(self.address)
        except OSError as exc:
            self.sock.close()
            raise LinkError(f"cannot reach {host}:{port}: {exc}") from None

    def _where(self) -> str:
        return f"{self.address[0]}:{self.address[1]}"

    def hello(self, inputs: Sequence[str], outputs: Sequence[str], t0: float) -> List[float]:
        """The handshake: the rig's outputs at t0 (it resends HELLO every 0.2 s until connect_timeout)."""
        msg = pack(HELLO, 0, t0, text=hello_text(inputs, outputs))
        end = time.monotonic() + self.connect_timeout
        while True:
            now = time.monotonic()
            if now >= end:
                raise LinkError(f"no welcome from the rig at {self._where()} within {self.connect_timeout:g} s "
                                "(is `cosim rig` running there?)")
            try:
                self.sock.send(msg)
            except OSError:
                pass
            wait_until = min(end, now + 0.2)
            while time.monotonic() < wait_until:
                got = self._receive(wait_until)
                if got is None:
                    continue
                kind, seq, _, _, body = got
                if kind == REFUSE:
                    raise LinkError(f"the rig at {self._where()} refused the bridge: {body}")
                if kind == WELCOME and seq == 0:
                    if len(body) != len(outputs):
                        raise LinkError(f"the rig at {self._where()} sent {len(body)} outputs, "
                                        f"expected {len(outputs)}")
                    return body

    def _receive(self, until: float):
        remaining = until - time.monotonic()
        if remaining <= 0:
            return None
        self.sock.settimeout(remaining)
        try:
            data = self.sock.recv(MAX_DATAGRAM)
        except socket.timeout:
            return None
        except OSError:        # ICMP port unreachable (no rig): wait out the time, do not spin
            time.sleep(max(0.0, until - time.monotonic()))
            return None
        try:
            return unpack(data)
        except ProtocolError:
            return None

    def step(self, seq: int, t: float, h: float, u: Sequence[float]) -> Optional[List[float]]:
        """Send STEP seq; the SAMPLE with that seq, or None when none came within the timeout.
        Older SAMPLEs read meanwhile count as late."""
        until = time.monotonic() + self.timeout
        try:
            self.sock.send(pack(STEP, seq, t, h, u))
        except OSError:
            pass
        while True:
            got = self._receive(until)
            if got is None:
                if time.monotonic() >= until:
                    self.lost += 1
                    return None
                continue
            kind, rseq, _, _, body = got
            if kind == SAMPLE and rseq == seq:
                return body
            if kind == SAMPLE and rseq < seq:
                self.late += 1

    def close(self) -> None:
        try:
            self.sock.send(pack(BYE, 0))
        except OSError:
            pass
        self.sock.close()
