"""The compiled kernels' on-disk cache is keyed on every source of the package: never stale."""

import importlib
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import pytest

import wpmpc_gym
from wpmpc_gym import kernel_cache

PKG = Path(wpmpc_gym.__file__).resolve().parent
KERNEL_MODULES = ("attitude", "core", "dynamics", "mission", "observation", "obstacle", "reward", "vehicle")


def test_every_cached_kernel_of_the_package_is_stamped_with_the_package_fingerprint():
    stamp = kernel_cache.fingerprint(PKG)
    seen = 0
    for name in KERNEL_MODULES:
        mod = importlib.import_module(f"wpmpc_gym.{name}")
        for obj in vars(mod).values():
            if isinstance(obj, numba.core.registry.CPUDispatcher) and obj.__module__ == mod.__name__:
                locator = obj._cache._impl.locator
                assert getattr(locator, "package_dir", None) == PKG, (name, obj.__name__)
                assert locator.get_source_stamp()[1] == stamp
                seen += 1
    assert seen >= 20  # the package's kernels, not an empty loop


def test_the_fingerprint_follows_every_file(tmp_path):
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "b.py").write_text("y = 2\n")
    before = kernel_cache.fingerprint(tmp_path)
    (tmp_path / "a.py").write_text("x = 3\n")
    assert kernel_cache.fingerprint(tmp_path) != before


A = """
import numba

@numba.njit(cache=True, inline="always")
def f():
    return {value}
"""
B = """
import numba

from .a import f

@numba.njit(cache=True)
def g():
    return f() + 0.5
"""


def _package(root: Path) -> Path:
    pkg = root / "pkgx"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text(A.format(value=1.0))
    (pkg / "b.py").write_text(B)
    return pkg


def _g(root: Path, hook: bool) -> float:
    code = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(root)!r})
        if {hook}:
            from wpmpc_gym.kernel_cache import install
            install({str(root / 'pkgx')!r})
        import pkgx.b
        print(pkgx.b.g())
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={"PATH": "", "PYTHONPATH": str(PKG.parent), "NUMBA_CACHE_DIR": "",
                              # no .pyc: an edit within the same second and of the same size would
                              # otherwise load a.py's old bytecode (Python's own mtime+size check)
                              "PYTHONDONTWRITEBYTECODE": "1"})
    return float(out.stdout.split()[-1])


@pytest.mark.slow
def test_an_edit_of_an_inlined_function_in_another_module_recompiles_the_kernel(tmp_path):
    """b.g inlines a.f; a.py is edited, b.py is not. numba's own stamp (b.py's hash) keeps the
    compiled g of before; the package stamp recompiles it."""
    plain, hooked = tmp_path / "plain", tmp_path / "hooked"
    plain.mkdir()
    hooked.mkdir()
    results = {}
    for root, hook in ((plain, False), (hooked, True)):
        pkg = _package(root)
        first = _g(root, hook)  # compiles and caches in pkgx/__pycache__
        (pkg / "a.py").write_text(A.format(value=20.0))
        results[hook] = (first, _g(root, hook))
    assert results[True] == (1.5, 20.5)
    if results[False] == (1.5, 20.5):
        pytest.skip("this numba invalidates a kernel's cache when an inlined function changes")
    assert results[False] == (1.5, 1.5)  # the stale kernel the package stamp prevents
