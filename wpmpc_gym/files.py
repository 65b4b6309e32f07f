"""Reading and writing the project's files: one YAML loader for every file kind, atomic writes.

YAML, read by :func:`load_yaml_file` (env/MPC configs, scenario sets, training configs, run
metadata), with two rules on top of PyYAML's safe loader:

* A key given twice in a mapping is an error naming the file, the key and the line (PyYAML
  keeps the last one silently). A key brought in by a merge key (``<<: *defaults``) may be
  overridden by the mapping's own key, as YAML's merge-key rule says.
* A file that is not UTF-8 is an error naming the file and the line of the first bad byte.
* Numbers follow YAML 1.2: ``1e2``, ``1e-4`` and ``-3E5`` are floats (YAML 1.1, PyYAML's
  default, reads them as strings unless they have a dot), so one rule holds in every file.

Writes go through :func:`write_atomic`: the bytes land in a temporary file beside the target,
then replace it in one rename, so an interrupted run never leaves a half-written file.
"""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml


class FileFormatError(ValueError):
    """A file that cannot be read as what it should be (the message names the file)."""


class _Loader(yaml.SafeLoader):
    """Safe loader: duplicate keys refused, YAML 1.2 floats."""


def _mapping(loader: _Loader, node: yaml.MappingNode) -> dict:
    # the mapping's own pairs come after the merged ones once flattened: a merged key may be
    # overridden by an own key (YAML's merge-key rule), an own key may not appear twice
    n_own = sum(1 for k, _ in node.value if k.tag != "tag:yaml.org,2002:merge")
    loader.flatten_mapping(node)
    n_merged = len(node.value) - n_own
    out: dict = {}
    own: set = set()
    for i, (key_node, value_node) in enumerate(node.value):
        key = loader.construct_object(key_node, deep=True)
        if i >= n_merged:
            if key in own:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}: a key may appear once per mapping",
                    key_node.start_mark)
            own.add(key)
        out[key] = loader.construct_object(value_node, deep=True)
    return out


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", re.compile(
    r"^[-+]?([0-9]+(\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$"), list("-+0123456789."))


#: The shipped configs (package data: present in a checkout, an editable and a regular install).
CONFIG_DIR = Path(__file__).resolve().parent / "configs"


def shipped(path: str | Path, folder: str = "") -> Path:
    """Resolve a config reference: an existing path as given; else a shipped one, written as
    the repository spells it (``configs/scenarios/ci.yaml``), relative to ``configs/``
    (``scenarios/ci.yaml``) or by name (``paper``, or ``ci`` with ``folder="scenarios"``).
    A reference that names nothing comes back unchanged (the caller's error names it)."""
    p = Path(path)
    if p.exists() or p.is_absolute():
        return p
    parts = p.parts[1:] if p.parts and p.parts[0] == "configs" else p.parts
    rel = Path(*parts) if parts else p
    names = [rel, rel.with_name(rel.name + ".yaml")]
    # the folder of the kind asked for first: "--scenarios paper" is scenarios/paper.yaml, not the
    # env config paper.yaml
    cands = ([CONFIG_DIR / folder / n for n in names] if folder else []) + [CONFIG_DIR / n for n in names]
    return next((c for c in cands if c.is_file()), p)


def loads(text: str, name: str = "<string>") -> Any:
    """Parse YAML text with the project's rules; FileFormatError names ``name`` and the line."""
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f", line {mark.line + 1}" if mark is not None else ""
        what = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise FileFormatError(f"{name}{where}: {what}") from None


def load_yaml_file(path: str | Path) -> Any:
    """The YAML document of a file (see the module rules); FileFormatError names the file."""
    p = Path(path)
    if p.is_dir():
        raise FileFormatError(f"{str(p)!r} is a folder, not a YAML file")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise FileFormatError(f"cannot read {str(p)!r}: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise FileFormatError(f"{str(p)!r}, line {line}: not UTF-8 text (byte {raw[exc.start]:#04x} at "
                              f"offset {exc.start}); save the file as UTF-8") from None
    return loads(text, repr(str(p)))


def write_atomic(path: str | Path, data: str | bytes | Callable[[Path], None]) -> Path:
    """Write ``data`` (text, bytes, or a function that writes a given path) to ``path``
    atomically: a temporary file in the same folder, then ``os.replace``."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=p.suffix, dir=p.parent)
    os.close(fd)
    try:
        if callable(data):
            data(Path(tmp))
        elif isinstance(data, bytes):
            Path(tmp).write_bytes(data)
        else:
            Path(tmp).write_text(data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600: give the file the usual permissions
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


def check_writable_folder(path: str | Path) -> Path:
    """``path`` as an output folder: not a file, and creatable and writable (checked by
    creating it and a probe file) before any work is spent; FileFormatError says why not."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise FileFormatError(f"output {str(p)!r} is a file, not a folder")
    for q in (p, *p.parents):  # the folder or one above it
        if q.is_symlink() and not q.exists():
            raise FileFormatError(f"output {str(q)!r} is a symbolic link to {os.readlink(q)!r}, which does "
                                  "not exist: create its target or give another --out")
    try:
        p.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".write-probe.", dir=p)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise FileFormatError(f"output folder {str(p)!r} cannot be written: "
                              f"{exc.strerror or exc}") from None
    return p


def check_new_file(path: str | Path, overwrite: bool, flag: str = "--overwrite") -> Path:
    """``path`` as a report to write: refused (FileFormatError) when it exists and ``overwrite``
    is off, so that no command replaces a committed file unless told to; its folder checked."""
    p = Path(path)
    if p.is_dir():
        raise FileFormatError(f"output {str(p)!r} is a folder, not a file")
    if p.exists() and not overwrite:
        raise FileFormatError(f"{str(p)!r} exists: pass {flag} to replace it, or --out elsewhere")
    check_writable_folder(p.parent if str(p.parent) else Path("."))
    return p


def file_digest(path: str | Path) -> str:
    """``sha256:<hex>`` of a file's bytes: the fingerprint a run records of its model files."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return "sha256:" + h.hexdigest()


#: The lock a run holds on its output folder (``claim_folder``).
LOCK_NAME = ".wpmpc.lock"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: alive
        return True
    return True


class FolderClaim:
    """A run's claim on its output folder: ``LOCK_NAME`` created exclusively, naming the holder
    (pid, host, command, start time); removed by :meth:`release` (or at interpreter exit). A
    lock whose holder is gone (same host, no such process) is stale and taken over with a
    warning line; a live holder's refuses the second run (FileFormatError naming it)."""

    def __init__(self, folder: str | Path):
        import atexit
        import json
        import socket
        import sys
        import time

        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        me = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%d %H:%M:%S"),
              "command": " ".join(sys.argv)[:300]}
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    held = json.loads(self.path.read_text() or "{}")
                except (OSError, ValueError):
                    held = {}
                pid, host = held.get("pid"), held.get("host")
                if isinstance(pid, int) and host == me["host"] and not _alive(pid):
                    print(f"wpmpc: {self.path} was left by a run that ended without releasing it "
                          f"(pid {pid}, started {held.get('started')}): taking it over", file=sys.stderr)
                    self.path.unlink(missing_ok=True)
                    continue
                who = (f"pid {pid} on {host}, started {held.get('started')}: {held.get('command')!r}"
                       if held else "a run whose lock cannot be read")
                raise FileFormatError(f"output folder {str(self.folder)!r} is in use by {who}; wait for it, "
                                      f"choose another --out, or delete {str(self.path)!r} if that run is "
                                      "gone") from None
            with os.fdopen(fd, "w") as fh:
                json.dump(me, fh)
            break
        self.held = True
        atexit.register(self.release)

    def release(self) -> None:
        if getattr(self, "held", False):
            self.path.unlink(missing_ok=True)
            self.held = False

    def __enter__(self) -> FolderClaim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def claim_folder(folder: str | Path) -> FolderClaim:
    """Claim ``folder`` (created if needed) for this run; see :class:`FolderClaim`."""
    check_writable_folder(folder)
    return FolderClaim(folder)
