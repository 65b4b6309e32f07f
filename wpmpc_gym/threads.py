"""numba's thread pool for the batched physics: its own runtime, a passive wait, set before the first kernel.

Why: the batched kernel (``dynamics._advance_parallel``, from ``dynamics.PARALLEL_MIN_VEHICLES``
vehicles on) runs on numba's OpenMP layer. Left to numba, that layer binds to whichever GNU
OpenMP runtime is in the process's global scope: in a script that imported torch first (every
SB3 script), torch's own ``libgomp``. Measured here (``results/benchmarks_threads.md``):

* numba then sets the shared runtime's thread count at each env step: a user's
  ``torch.set_num_threads(1)`` silently became 2 after the first step of a 256-vehicle env;
* GNU OpenMP's default wait policy spins a thread for up to 300,000 iterations after each
  region; beside another job the region then waits a scheduler time slice for a thread with no
  core: with one core held by a busy process the batched env at 256 vehicles made 5,639
  simulated s per wall s on numba's own pool, 18,802 on one thread.

What :func:`configure` does, once, right before numba's pool starts (the first parallel kernel
call, or an explicit call), each item only where the user has not set it:

* numba's threading layer: ``omp`` first, then numba's own order where it cannot load
  (``NUMBA_THREADING_LAYER`` or a ``numba.config`` value other than ``default`` wins);
* numba's OpenMP layer is loaded with ``RTLD_DEEPBIND``, so it binds to the runtime it links
  (the system's ``libgomp.so.1.0.0``) and never to torch's: torch's thread count and wait policy
  stay exactly the user's, whatever the import order;
* that runtime waits passively (``OMP_WAIT_POLICY=PASSIVE`` in the environment while numba loads
  it, then the environment is restored, so torch's runtime never sees it); a user's own
  ``OMP_WAIT_POLICY`` or ``GOMP_SPINCOUNT`` wins (it then applies to both runtimes, as OpenMP
  defines). Measured: beside a busy core the passive pool keeps the one-thread speed (18,436, 3.3x
  numba's own pool), on the idle machine 0.75x numba's own pool in that run;
* nothing about torch. torch's own default threads cost an SB3 script far more beside another
  job than the physics does (SB3 PPO on CartPole, no wpmpc code: 18,609 -> 1,766 env steps/s with
  one core busy, ``results/benchmarks_threads_cartpole.md``); the README's "Threads" section
  gives the numbers and the one-line fix.

The thread count stays numba's (``NUMBA_NUM_THREADS``, ``numba.set_num_threads``); batches below
``dynamics.PARALLEL_MIN_VEHICLES`` vehicles run serially, without the pool.
``WPMPC_GYM_THREADS=off`` leaves numba's threading exactly as numba would start it.
"""

from __future__ import annotations

import os
import sys
import threading
from typing import Any

#: The layer the kernels use unless the user names one (numba's ``workqueue`` layer made about
#: two thirds of the OpenMP layer's speed at 256 vehicles on the idle machine in a measurement by
#: hand, not in the benchmark table, and it aborts the process on concurrent launches from two
#: Python threads; TBB is not installed by default).
LAYER = "omp"
#: The wait policy given to numba's OpenMP runtime.
WAIT_POLICY = "PASSIVE"
#: Set to ``off`` to leave numba's threading exactly as numba starts it.
ENV_SWITCH = "WPMPC_GYM_THREADS"

_lock = threading.Lock()
_state: dict[str, Any] = {"configured": False, "report": None}


def _user_set_layer(config: Any) -> bool:
    return "NUMBA_THREADING_LAYER" in os.environ or str(config.THREADING_LAYER).lower() != "default"


def configure() -> dict[str, Any]:
    """Start numba's thread pool with the package's defaults (idempotent, thread-safe).

    Returns what was chosen: ``layer`` (numba's threading layer in use), ``wait_policy`` (what
    numba's runtime was given, or ``None`` where the user's setting or numba's own was kept),
    ``threads`` (numba's thread count) and ``reason`` (one line per decision).
    """
    with _lock:
        if _state["configured"]:
            return dict(_state["report"])
        import numba
        from numba.np.ufunc import parallel

        config: Any = numba.config
        reasons: list[str] = []
        wait: str | None = None
        off = os.environ.get(ENV_SWITCH, "").strip().lower() in ("off", "0", "false", "no")
        already = bool(getattr(parallel, "_is_initialized", False))
        if off:
            reasons.append(f"{ENV_SWITCH}=off: numba's own threading")
        elif already:
            reasons.append("numba's pool was started before wpmpc_gym configured it: left as is")
        else:
            if _user_set_layer(config):
                reasons.append(f"threading layer {config.THREADING_LAYER!r} set by the user")
            else:  # the first of numba's layers that loads, OpenMP first (numba's order puts TBB first)
                config.THREADING_LAYER_PRIORITY = [LAYER] + [b for b in ("tbb", "omp", "workqueue") if b != LAYER]
                reasons.append(f"threading layer {LAYER!r} first (wpmpc_gym default)")
            user_wait = [k for k in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT") if k in os.environ]
            saved = os.environ.get("OMP_WAIT_POLICY")
            if user_wait:
                reasons.append(f"wait policy from the user's {', '.join(user_wait)}")
            else:
                os.environ["OMP_WAIT_POLICY"] = WAIT_POLICY
            flags = sys.getdlopenflags()
            # RTLD_DEEPBIND: numba's OpenMP layer binds to the runtime it links (the system's
            # libgomp.so.1.0.0), not to torch's libgomp where torch was imported first. Shared,
            # numba's launches set torch's thread count at every env step (measured: a user's
            # torch.set_num_threads(1) became 2) and its regions waited on torch's spinning pool.
            deep = getattr(os, "RTLD_DEEPBIND", 0)
            sys.setdlopenflags(flags | deep)
            try:
                parallel._launch_threads()
            finally:  # torch's runtime, loaded before or after, never sees this value
                sys.setdlopenflags(flags)
                if not user_wait:
                    if saved is None:
                        os.environ.pop("OMP_WAIT_POLICY", None)
                    else:  # pragma: no cover - user_wait covers a set variable
                        os.environ["OMP_WAIT_POLICY"] = saved
            if not user_wait and numba.threading_layer() == "omp":
                wait = WAIT_POLICY
                reasons.append(f"numba's OpenMP runtime waits {WAIT_POLICY.lower()}ly (wpmpc_gym default)")
            if deep:
                reasons.append("numba's OpenMP layer bound to its own runtime (RTLD_DEEPBIND), not torch's")
        parallel._launch_threads()  # idempotent; with the switch off, what the first kernel would do
        _state["configured"] = True
        _state["report"] = {"layer": numba.threading_layer(), "wait_policy": wait,
                            "threads": numba.get_num_threads(), "reason": "; ".join(reasons)}
        return dict(_state["report"])


def ensure() -> None:
    """:func:`configure` once; a cheap check on every later call (the kernels' entry point)."""
    if not _state["configured"]:
        configure()


class FreeCores:
    """The cores other processes left free since the last call (Linux ``/proc/stat``).

    ``free()`` = cores - (CPU time of the whole machine minus this process's own, per wall
    second, since the previous call). For a caller that sizes its own thread team to the machine
    as it is now (``experiments.training.train``'s ``torch_threads: auto`` before each update). Where
    ``/proc/stat`` cannot be read, every core counts as free.
    """

    def __init__(self) -> None:
        self.cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        self._tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
        self._last = self._read()

    def _read(self) -> tuple[float, float, float] | None:
        import time

        try:
            with open("/proc/stat") as fh:
                vals = [int(x) for x in fh.readline().split()[1:9]]
        except (OSError, ValueError):
            return None
        busy = (sum(vals) - vals[3] - vals[4]) / self._tick  # all but idle and iowait, CPU-seconds
        t = os.times()
        return busy, t.user + t.system, time.monotonic()

    def free(self) -> float:
        now = self._read()
        last, self._last = self._last, now
        if now is None or last is None or now[2] - last[2] <= 0:
            return float(self.cores)
        others = max(0.0, (now[0] - last[0]) - (now[1] - last[1])) / (now[2] - last[2])
        return max(0.0, self.cores - others)
