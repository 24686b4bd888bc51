"""``cosim pack SYSTEM.ssd -o SYSTEM.ssp``: the archive other SSP tools import.

The archive holds ``SystemStructure.ssd`` at its root, a copy of the input SSD in which every
``source`` (components, parameter bindings, parameter mappings) is rewritten to
``resources/<file>``, and those files under ``resources/``: FMUs (a file, or an unzipped FMU
folder as a folder), ``.ssv``, ``.ssm``, CSV tables, and referenced systems (an ``.ssp`` as
is; an ``.ssd`` packed the same way into ``resources/<name>.ssp``, so that its own relative
sources stay valid). Two different files with one name become ``name``, ``name_2``, ...
(SSP 1.0/2.0: sources inside an SSP are relative URIs, "resources/MyDemoFMU.fmu").

The output is refused if it is one of the inputs; it is written to a temporary file beside
it and renamed into place, so a failed pack leaves no half archive.
"""
from __future__ import annotations

import os
import tempfile
import zipfile
from typing import Dict, List, Optional, Set
from urllib.parse import quote

from .errors import ConfigError
from . import ssp_files as files

_NS_SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
_SOURCED = ("Component", "ParameterBinding", "ParameterMapping", "SignalDictionary")


class _Packer:
    def __init__(self, ssd: str):
        self.ssd = os.path.abspath(ssd)
        self.entries: Dict[str, str] = {}      # archive name -> local path (file or folder)
        self.by_path: Dict[str, str] = {}      # local path -> archive name
        self.inputs: Set[str] = {self.ssd}
        self.nested: List[str] = []            # temporary nested archives to remove

    def _entry(self, local: str, name: str) -> str:
        if local in self.by_path:
            return self.by_path[local]
        stem, ext = os.path.splitext(name)
        cand, n = f"resources/{name}", 1
        while cand in self.entries:
            n += 1
            cand = f"resources/{stem}_{n}{ext}"
        self.entries[cand] = local
        self.by_path[local] = cand
        return cand

    def run(self) -> bytes:
        from lxml import etree
        if not os.path.isfile(self.ssd):
            raise ConfigError([f"system file {self.ssd!r} does not exist"])
        if zipfile.is_zipfile(self.ssd):
            raise ConfigError([f"{self.ssd} is already an SSP archive; pack takes an .ssd"])
        try:
            parser = etree.XMLParser(resolve_entities=False, no_network=True)
            tree = etree.parse(self.ssd, parser)
        except etree.XMLSyntaxError as exc:
            raise ConfigError([f"{self.ssd}: not well-formed XML: {exc}"]) from None
        base = os.path.dirname(self.ssd)
        problems: List[str] = []
        for el in tree.getroot().iter():
            if not isinstance(el.tag, str) or not el.tag.startswith("{" + _NS_SSD + "}"):
                continue
            local_name = el.tag.split("}", 1)[1]
            src = el.get("source")
            if local_name not in _SOURCED or not src:
                continue
            what = f"{self.ssd}:{el.sourceline}: {local_name.lower()} " + repr(el.get("name") or "")
            try:
                kind, p, fragment = files.split_source(src, what)
            except ConfigError as exc:
                problems.extend(exc.problems)
                continue
            path = os.path.normpath(p if kind == "file" else os.path.join(base, *p.split("/")))
            if not os.path.exists(path):
                hint = " (run `cosim build`?)" if path.endswith(".fmu") else ""
                problems.append(f"{what}: {src!r} ({path}) does not exist{hint}")
                continue
            self.inputs.add(path)
            name = os.path.basename(path.rstrip(os.sep))
            if path.lower().endswith(".ssd") and local_name == "Component":
                inner = _Packer(path)
                data = inner.run()
                self.inputs |= inner.inputs
                fd, tmp = tempfile.mkstemp(suffix=".ssp", prefix="cosim_pack_")
                with os.fdopen(fd, "wb") as fh:
                    fh.write(data)
                self.nested.append(tmp)
                entry = self._entry(tmp, os.path.splitext(name)[0] + ".ssp")
            else:
                entry = self._entry(path, name)
            el.set("source", quote(entry) + (f"#{quote(fragment)}" if fragment else ""))
        if problems:
            raise ConfigError(problems)
        ssd_bytes = etree.tostring(tree, xml_declaration=True, encoding="UTF-8")
        return self._zip(ssd_bytes)

    def _zip(self, ssd_bytes: bytes) -> bytes:
        import io
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("SystemStructure.ssd", ssd_bytes)
            for entry, local in sorted(self.entries.items()):
                if os.path.isdir(local):
                    for dirpath, _, names in os.walk(local):
                        for n in sorted(names):
                            full = os.path.join(dirpath, n)
                            rel = os.path.relpath(full, local).replace(os.sep, "/")
                            zf.write(full, f"{entry}/{rel}")
                else:
                    # FMUs are zips already: store them, do not deflate twice
                    zf.write(local, entry, zipfile.ZIP_STORED if local.endswith((".fmu", ".ssp"))
                             else zipfile.ZIP_DEFLATED)
        for t in self.nested:
            try:
                os.remove(t)
            except OSError:
                pass
        return buf.getvalue()


def pack(ssd: str, out: str) -> List[str]:
    """Pack ``ssd`` and what it references into the SSP archive ``out``; return the archive's
    entry names. Refuses (ConfigError) an ``out`` that is one of the inputs."""
    p = _Packer(ssd)
    out_abs = os.path.abspath(out)
    if out_abs == p.ssd:
        raise ConfigError([f"-o {out}: is the input system file; choose another name"])
    data = p.run()
    for i in p.inputs:
        if os.path.exists(out_abs) and os.path.exists(i) and os.path.samefile(i, out_abs):
            raise ConfigError([f"-o {out}: is an input of the system ({i}); choose another name"],
                              "cosim pack")
        if os.path.abspath(i) == out_abs or (os.path.isdir(i) and out_abs.startswith(i + os.sep)):
            raise ConfigError([f"-o {out}: is an input of the system ({i}); choose another name"],
                              "cosim pack")
    folder = os.path.dirname(out_abs) or "."
    if not os.path.isdir(folder):
        raise ConfigError([f"-o {out}: the folder {folder} does not exist"])
    fd, tmp = tempfile.mkstemp(prefix=".cosim_pack_", suffix=".ssp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, out_abs)
    except BaseException:
        try:
            os.remove(tmp)
        except OSError:
            pass
        raise
    return ["SystemStructure.ssd"] + sorted(p.entries)


def add_command(sub) -> None:
    """Register ``cosim pack`` on the CLI's subparsers."""
    pk = sub.add_parser("pack", help="pack a system (.ssd) and the files it references into an "
                        ".ssp archive that other SSP tools import")
    pk.add_argument("system", help="SSP system file (.ssd)")
    pk.add_argument("-o", "--out", required=True, help="the .ssp to write")
    pk.set_defaults(cosim_command=_cmd_pack)


def _cmd_pack(a, plugins=None) -> int:
    import sys
    names = pack(a.system, a.out)
    print(f"wrote {a.out}: {len(names)} entries ({', '.join(names)})", file=sys.stderr)
    return 0


def _main(argv: Optional[List[str]] = None) -> int:   # pragma: no cover - the CLI uses add_command
    import argparse
    ap = argparse.ArgumentParser(prog="cosim pack")
    sub = ap.add_subparsers(dest="command")
    add_command(sub)
    a = ap.parse_args(["pack"] + list(argv or []))
    return a.cosim_command(a)
