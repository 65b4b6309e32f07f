"""Reading and writing the project's files: one YAML loader for every file kind, atomic writes.

YAML, read by :func:`load_yaml_file` (env/MPC configs, scenario sets, training configs, run
metadata), with two rules on top of PyYAML's safe loader:

* A key given twice in a mapping is an error naming the file, the key and the line (PyYAML
  keeps the last one silently).
* Numbers follow YAML 1.2: ``1e2``, ``1e-4`` and ``-3E5`` are floats (YAML 1.1, PyYAML's
  default, reads them as strings unless they have a dot), so one rule holds in every file.

Writes go through :func:`write_atomic`: the bytes land in a temporary file beside the target,
then replace it in one rename, so an interrupted run never leaves a half-written file.
"""

from __future__ import annotations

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
    loader.flatten_mapping(node)
    out: dict = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        if key in out:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}: a key may appear once per mapping",
                key_node.start_mark)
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
    cands = [CONFIG_DIR / n for n in names] + ([CONFIG_DIR / folder / n for n in names] if folder else [])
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
    try:
        text = p.read_text()
    except OSError as exc:
        raise FileFormatError(f"cannot read {str(p)!r}: {exc.strerror or exc}") from None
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
