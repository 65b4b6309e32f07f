"""numba's on-disk kernel cache, keyed on every source file of the package.

``numba.njit(cache=True)`` stamps a compiled kernel with a hash of the one file that defines it.
The kernels here inline functions and constants of other modules (``dynamics.py`` compiles in
``attitude.py`` and ``vehicle.py``; ``core.py`` compiles in ``mission``, ``observation``,
``obstacle`` and ``reward``), so an edit of one of those left another module's compiled kernel
stale: the old code kept running, silently. Measured in the development tree at ddcb55a, whose
cache predated such an edit: the first validation of a PPO training run returned -1337.8, where
a fresh compile (a clean clone, or ``NUMBA_CACHE_DIR`` pointing at an empty folder) returns
-1576.3; the shipped runs and results were all produced from fresh compiles.

:func:`install` makes the stamp of every kernel defined in a package folder include a hash of
all the ``.py`` files of that folder, so an edit of any of them recompiles every kernel of the
package (about 15 s once). Importing this module installs it for ``wpmpc_gym``;
``wpmpc_gym/__init__.py`` imports it before any kernel module. Functions outside the folder keep numba's own stamps.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path
from typing import Any


def fingerprint(package_dir: str | Path) -> str:
    """SHA-256 of the names and contents of the folder's ``.py`` files (sorted by name)."""
    h = hashlib.sha256()
    for p in sorted(Path(package_dir).glob("*.py")):
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def _internals() -> tuple[Any, tuple[type, ...]] | None:
    """numba's cache implementation class and the three file-backed locators (their names lost
    the leading underscore in numba 0.61), or None if this numba has neither spelling."""
    try:
        from numba.core import caching
    except ImportError:
        return None

    def get(name: str) -> Any:
        return getattr(caching, name, None) or getattr(caching, "_" + name, None)

    impl = get("CacheImpl")
    bases = tuple(get(n) for n in ("UserProvidedCacheLocator", "InTreeCacheLocator",
                                   "UserWideCacheLocator"))
    if impl is None or None in bases or not isinstance(getattr(impl, "_locator_classes", None), list):
        return None
    return impl, bases


def _writable(folder: Path) -> bool:
    from .files import FileFormatError, check_writable_folder  # the package's one probe

    try:
        check_writable_folder(folder)
        return True
    except FileFormatError:
        return False


def ensure_writable_cache(package_dir: str | Path) -> str | None:
    """Where neither the package's ``__pycache__`` nor numba's user-wide cache can be written (a
    read-only checkout with a read-only home), numba refuses ``cache=True`` at import with a
    traceback; point its cache at a folder of the temporary directory instead (a warning says
    so). Returns that folder, or None where nothing was changed."""
    import numba

    config: Any = numba.config
    if config.CACHE_DIR:
        return None  # the user's NUMBA_CACHE_DIR: numba's own error names it if unwritable
    if _writable(Path(package_dir) / "__pycache__"):
        return None
    home_cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "numba"
    if _writable(home_cache):
        return None
    tmp = Path(tempfile.gettempdir()) / f"wpmpc_gym-numba-{os.getuid() if hasattr(os, 'getuid') else 0}"
    if not _writable(tmp):
        raise RuntimeError(f"wpmpc_gym: no writable folder for numba's kernel cache ({package_dir}/__pycache__, "
                           f"{home_cache} and {tmp} are read-only): set NUMBA_CACHE_DIR to a writable folder")
    config.CACHE_DIR = str(tmp)
    import warnings

    warnings.warn(f"wpmpc_gym: the package folder and {home_cache} are read-only; numba's kernel cache "
                  f"is {tmp} (set NUMBA_CACHE_DIR to choose)", RuntimeWarning, stacklevel=3)
    return str(tmp)


def install(package_dir: str | Path) -> None:
    """Key numba's cache of the kernels defined in ``package_dir`` on :func:`fingerprint` too.

    Call it before the modules defining the kernels are imported (numba picks a kernel's cache
    locator when the decorator runs). If this numba's caching internals are not the ones this
    was written for, the whole process's numba cache moves to a folder named by the
    fingerprint instead (``numba.config.CACHE_DIR``, with a warning): still never stale."""
    folder = Path(package_dir).resolve()
    ensure_writable_cache(folder)
    stamp = fingerprint(folder)
    found = _internals()
    if found is None:
        import warnings

        import numba

        config: Any = numba.config
        cache = Path(config.CACHE_DIR or Path.home() / ".cache" / "numba") / f"wpmpc_gym-{stamp[:16]}"
        config.CACHE_DIR = str(cache)
        warnings.warn(f"numba {numba.__version__}: its cache locators are not the known ones; "
                      f"numba's cache for this process is {cache}", RuntimeWarning, stacklevel=2)
        return
    impl, bases = found
    if any(getattr(c, "package_dir", None) == folder for c in impl._locator_classes):
        return  # installed already (a re-import)

    def stamped(base: type) -> type:
        def get_source_stamp(self: Any) -> Any:
            return (base.get_source_stamp(self), stamp)  # type: ignore[attr-defined]

        def from_function(cls: Any, py_func: Any, py_file: str) -> Any:
            if Path(py_file).resolve().parent != folder:
                return None  # not ours: numba's own locators take it
            return super(new, cls).from_function(py_func, py_file)

        new: Any = type(f"Package{base.__name__}", (base,),
                        {"package_dir": folder, "get_source_stamp": get_source_stamp,
                         "from_function": classmethod(from_function)})
        return new

    impl._locator_classes = [*map(stamped, bases), *impl._locator_classes]


install(Path(__file__).resolve().parent)  # on import: wpmpc_gym/__init__.py imports this first
