"""Run a command in a private network namespace that holds only loopback (for local Ray).

Ray registers its raylet and workers on the machine's network address even when told
``--node-ip-address=127.0.0.1`` (ray-project/ray issues 26293 and 33554). Inside
``unshare -rn`` (a user and network namespace: no root needed where user namespaces are enabled)
with ``lo`` up, it uses 127.0.0.1 throughout and nothing can leave the machine.

    python -m experiments.netns python -m experiments.evaluate --scenarios ... --ray
"""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

IPV4 = re.compile(r"\b(?:\d{1,3}\.){3}\d{1,3}\b")
#: Addresses that may appear in Ray's logs inside the namespace: loopback, and the public DNS
#: server Ray probes (and fails to reach: there is no route) to guess its own address.
ALLOWED = {"127.0.0.1", "0.0.0.0", "8.8.8.8"}


def available() -> tuple[bool, str]:
    """Whether private network namespaces work here, and why not if they do not."""
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return False, "unshare or ip (util-linux, iproute2) not installed"
    r = subprocess.run(["unshare", "-rn", "sh", "-c", "ip link set lo up && ip -o addr"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        return False, f"user/network namespaces unavailable: {r.stderr.strip()[:200]}"
    return True, ""


def wrap(argv: list[str]) -> list[str]:
    """The command line that runs ``argv`` inside a loopback-only namespace."""
    return ["unshare", "-rn", "sh", "-c", "ip link set lo up && exec " + shlex.join(argv)]


def foreign_addresses(ray_logs: Path) -> set[str]:
    """IPv4 addresses in Ray's session logs other than the allowed ones (empty: clean)."""
    found: set[str] = set()
    for f in ray_logs.rglob("*"):
        if f.is_file():
            try:
                found |= set(IPV4.findall(f.read_text(errors="ignore")))
            except OSError:
                continue
    return found - ALLOWED


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if not args or args[0] in ("-h", "--help"):
        print("usage: python -m experiments.netns COMMAND [ARGS...]\n\n"
              "Run COMMAND in a new network namespace with only the loopback interface up "
              "(unshare -rn), e.g. a local Ray instance that must not reach the network.")
        return 0 if args else 2
    ok, why = available()
    if not ok:
        print(f"netns: {why}", file=sys.stderr)
        return 2
    return subprocess.call(wrap(args))


if __name__ == "__main__":
    sys.exit(main())
