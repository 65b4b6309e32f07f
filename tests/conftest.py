"""Suite-wide hooks: on a failing run, the versions a failure may depend on, at the end of the
output (where a CI log's tail shows them)."""

import platform
from importlib import metadata

PACKAGES = ("numpy", "scipy", "numba", "osqp", "daqp", "gymnasium", "stable-baselines3", "torch")


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    if exitstatus == 0:
        return
    found = []
    for name in PACKAGES:
        try:
            found.append(f"{name}=={metadata.version(name)}")
        except metadata.PackageNotFoundError:
            found.append(f"{name} (not installed)")
    terminalreporter.write_line(f"versions: python {platform.python_version()} {platform.machine()} "
                                + " ".join(found))
