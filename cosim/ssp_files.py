"""Where SSP ``source`` attributes point, and reading an ``.ssp`` archive safely.

SSP sources are URI references (RFC 3986; SSP 1.0/2.0 ``source`` is ``xs:anyURI``, "for the
resolution of relative URIs the base URI is the URI of the SSD"): a relative reference is
percent-decoded and resolved against the folder of the file that holds it, ``file:`` URIs
are decoded to local paths, every other scheme (``http:``, ``https:``, ...) is refused by
name. A fragment (``other.ssp#Variant.ssd``) names a non-default SSD inside an SSP.

An archive is never extracted whole: only the entries the system uses (its SSDs, and the
FMUs, .ssv, .ssm and .csv files they reference) are, each checked for traversal and against
a size limit per entry and in total (default 2 GiB each; ``COSIM_SSP_MAX_BYTES`` or the
``max_bytes`` argument of ``load_system`` overrides it).
"""
from __future__ import annotations

import os
import posixpath
import shutil
import tempfile
import zipfile
from typing import Dict, List, Optional, Tuple
from urllib.parse import unquote, urlsplit
from urllib.request import url2pathname

from .errors import ConfigError

DEFAULT_MAX_BYTES = 2 * 1024 ** 3
MAX_BYTES_ENV = "COSIM_SSP_MAX_BYTES"


def max_bytes_setting(arg: Optional[int] = None) -> int:
    if arg is not None:
        return int(arg)
    raw = os.environ.get(MAX_BYTES_ENV)
    if raw:
        try:
            v = int(float(raw))
            if v > 0:
                return v
        except ValueError:
            pass
        raise ConfigError([f"{MAX_BYTES_ENV}={raw!r}: expected a positive number of bytes"])
    return DEFAULT_MAX_BYTES


def split_source(source: Optional[str], what: str) -> Tuple[str, str, str]:
    """A source URI reference -> (kind, path, fragment), kind 'file' (absolute local path)
    or 'relative' (a decoded relative path, '/'-separated). Refuses other schemes."""
    if source is None or not source.strip():
        raise ConfigError([f"{what} has an empty source"])
    s = source.strip()
    parts = urlsplit(s)
    scheme = parts.scheme.lower()
    if len(scheme) == 1 and s[1:2] == ":":          # a Windows drive letter, not a scheme
        raise ConfigError([f"{what}: source {source!r}: a Windows path; use a relative URI "
                           "or a file: URI"])
    if scheme == "file":
        if parts.netloc not in ("", "localhost"):
            raise ConfigError([f"{what}: source {source!r}: file: URIs on another host are "
                               "not supported"])
        return "file", url2pathname(unquote(parts.path)), unquote(parts.fragment)
    if scheme:
        raise ConfigError([f"{what}: source {source!r}: only relative or file: URIs are "
                           f"supported, not {scheme}:"])
    path = unquote(parts.path)
    if not path:
        raise ConfigError([f"{what} has an empty source ({source!r})"])
    return ("file" if path.startswith("/") else "relative"), path, unquote(parts.fragment)


class Archive:
    """A zipped .ssp opened for selective extraction into one temporary folder."""

    def __init__(self, path: str, where: str, tmp_root: str, max_bytes: int):
        self.path = path
        self.where = where
        self.max_bytes = max_bytes
        self.extracted_bytes = 0
        try:
            self.zf = zipfile.ZipFile(path)
            self.infos: Dict[str, zipfile.ZipInfo] = {i.filename: i for i in self.zf.infolist()}
        except (zipfile.BadZipFile, OSError) as exc:
            raise ConfigError([f"{where} is not an SSP archive (zip): {exc}"]) from None
        self.folder = tempfile.mkdtemp(prefix="ssp_", dir=tmp_root)

    def close(self):
        self.zf.close()

    def has(self, member: str) -> bool:
        return member in self.infos or any(n.startswith(member.rstrip("/") + "/") for n in self.infos)

    def _check_name(self, name: str):
        if name.startswith("/") or "\\" in name or ":" in name or ".." in name.split("/"):
            raise ConfigError([f"{self.where}: zip entry {name!r} lies outside the archive's "
                               "folder; refusing to extract it"])

    def _extract_one(self, info: zipfile.ZipInfo) -> str:
        self._check_name(info.filename)
        if info.file_size > self.max_bytes:
            raise ConfigError([f"{self.where}: entry {info.filename!r} is {info.file_size} bytes, "
                               f"more than the limit of {self.max_bytes} bytes per entry "
                               f"(set {MAX_BYTES_ENV} to allow it)"])
        if self.extracted_bytes + info.file_size > self.max_bytes:
            raise ConfigError([f"{self.where}: extracting {info.filename!r} ({info.file_size} "
                               f"bytes) would exceed the limit of {self.max_bytes} bytes in "
                               f"total (set {MAX_BYTES_ENV} to allow it)"])
        dest = os.path.join(self.folder, *info.filename.split("/"))
        if os.path.exists(dest):
            return dest
        if info.is_dir():
            os.makedirs(dest, exist_ok=True)
            return dest
        os.makedirs(os.path.dirname(dest), exist_ok=True)
        written = 0
        try:
            with self.zf.open(info) as src, open(dest, "wb") as out:
                while True:
                    chunk = src.read(1 << 20)
                    if not chunk:
                        break
                    written += len(chunk)
                    # the header's size may lie: count what really comes out
                    if written > info.file_size or self.extracted_bytes + written > self.max_bytes:
                        raise ConfigError([f"{self.where}: entry {info.filename!r} inflates to "
                                           f"more than its declared {info.file_size} bytes or "
                                           f"the {self.max_bytes}-byte limit; refusing it"])
                    out.write(chunk)
        except (zipfile.BadZipFile, OSError, EOFError, RuntimeError) as exc:
            raise ConfigError([f"{self.where}: cannot extract {info.filename!r}: {exc}"]) from None
        except ConfigError:
            try:
                os.remove(dest)
            except OSError:
                pass
            raise
        self.extracted_bytes += written
        return dest

    def extract(self, member: str) -> str:
        """Extract one entry (a file, or every entry under a folder) and return its path."""
        self._check_name(member)
        member = member.rstrip("/")
        if member in self.infos:
            return self._extract_one(self.infos[member])
        under = [i for n, i in self.infos.items() if n.startswith(member + "/")]
        if not under:
            raise KeyError(member)
        for i in under:
            self._extract_one(i)
        return os.path.join(self.folder, *member.split("/"))


def resolve_in_archive(archive: Archive, ssd_member: str, rel: str, what: str, source: str) -> str:
    member = posixpath.normpath(posixpath.join(posixpath.dirname(ssd_member), rel))
    if member.startswith("../") or member == "..":
        raise ConfigError([f"{what}: source {source!r} leaves the archive {archive.where}"])
    try:
        return archive.extract(member)
    except KeyError:
        raise ConfigError([f"{what}: source {source!r}: {archive.where} has no entry "
                           f"{member!r}"]) from None


def cleanup(folders: List[str]):
    for d in folders:
        shutil.rmtree(d, ignore_errors=True)
