"""numba's thread pool (wpmpc_gym.threads): its own runtime, a passive wait, the user's settings kept.

Each case runs in a fresh interpreter: the pool is started once per process, by the first
parallel kernel call.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CLEAN = {k: v for k, v in os.environ.items()
         if k not in ("NUMBA_NUM_THREADS", "OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "WPMPC_GYM_THREADS",
                      "NUMBA_THREADING_LAYER", "OMP_NUM_THREADS")}


def _run(code: str, **env: str) -> dict:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         env={**CLEAN, **env}, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


STEP_64 = """
import json, os, numpy as np
{pre}
import wpmpc_gym
from wpmpc_gym import threads
from wpmpc_gym.vector_env import WaypointQuadVectorEnv
env = WaypointQuadVectorEnv(64)          # above dynamics.PARALLEL_MIN_VEHICLES: the pool starts
env.reset(seed=0)
for _ in range(3):
    env.step(np.zeros((64, 3)))
rep = threads.configure()
rep["env_wait"] = os.environ.get("OMP_WAIT_POLICY")
{post}
print(json.dumps(rep))
"""


def test_torch_thread_count_is_the_users_after_a_parallel_step():
    # torch imported first, as in an SB3 script: numba's pool used to bind to torch's OpenMP
    # runtime and set its thread count at every step (1 became 2)
    code = STEP_64.format(pre="import torch\ntorch.set_num_threads(1)",
                          post="rep['torch'] = torch.get_num_threads()")
    rep = _run(code)
    assert rep["torch"] == 1
    assert rep["layer"] == "omp" and rep["wait_policy"] == "PASSIVE"
    assert rep["env_wait"] is None  # the environment is restored: torch never sees the value


def test_torch_imported_after_the_pool_keeps_its_default_count():
    alone = _run("import json, torch; print(json.dumps({'torch': torch.get_num_threads()}))")
    rep = _run(STEP_64.format(pre="", post="import torch\nrep['torch'] = torch.get_num_threads()"))
    assert rep["torch"] == alone["torch"]
    assert rep["env_wait"] is None


def test_users_wait_policy_and_layer_win():
    rep = _run(STEP_64.format(pre="", post=""), OMP_WAIT_POLICY="ACTIVE")
    assert rep["wait_policy"] is None and "user's OMP_WAIT_POLICY" in rep["reason"]
    assert rep["env_wait"] == "ACTIVE"
    rep = _run(STEP_64.format(pre="", post=""), NUMBA_THREADING_LAYER="workqueue")
    assert rep["layer"] == "workqueue" and "set by the user" in rep["reason"]


def test_switch_off_leaves_numba_alone():
    rep = _run(STEP_64.format(pre="", post=""), WPMPC_GYM_THREADS="off")
    assert rep["wait_policy"] is None and "WPMPC_GYM_THREADS=off" in rep["reason"]


def test_serial_batches_do_not_start_the_pool():
    code = """
import json, numpy as np
from numba.np.ufunc import parallel
from wpmpc_gym.vector_env import WaypointQuadVectorEnv
from wpmpc_gym.dynamics import PARALLEL_MIN_VEHICLES
n = PARALLEL_MIN_VEHICLES - 1
env = WaypointQuadVectorEnv(n); env.reset(seed=0); env.step(np.zeros((n, 3)))
print(json.dumps({"started": bool(parallel._is_initialized)}))
"""
    assert _run(code) == {"started": False}


RATE_256 = """
import json, time, numpy as np
from wpmpc_gym.vector_env import WaypointQuadVectorEnv
env = WaypointQuadVectorEnv(256); env.reset(seed=0)
a = np.zeros((256, 3))
for _ in range(5):
    env.step(a)
k, t = 0, time.perf_counter()
while time.perf_counter() - t < 1.5:
    env.step(a); k += 1
print(json.dumps({"rate": k / (time.perf_counter() - t)}))
"""


@pytest.mark.slow
def test_defaults_beside_a_busy_core_keep_the_one_thread_speed():
    """The regression this module fixes, on a small case: 256 vehicles with one core held by a
    busy process. numba's default spinning pool ran at 0.3-0.45x its one-thread speed there
    (results/benchmarks_threads.md); the defaults must stay above 0.6x (measured about 1.0)."""
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.3)
        ratios = []
        for _ in range(3):
            default = _run(RATE_256)["rate"]
            one = _run(RATE_256, NUMBA_NUM_THREADS="1")["rate"]
            ratios.append(default / one)
    finally:
        busy.kill()
        busy.wait()
    assert statistics.median(ratios) > 0.6, ratios


def test_free_cores_sees_another_process_and_not_its_own_work():
    from wpmpc_gym.threads import FreeCores

    if not os.path.exists("/proc/stat"):
        pytest.skip("no /proc/stat")
    fc = FreeCores()
    t = time.perf_counter()
    while time.perf_counter() - t < 0.5:  # this process's own work is not "other"
        pass
    own = fc.free()
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(1.0)
        fc.free()
        time.sleep(1.0)
        other = fc.free()
    finally:
        busy.kill()
        busy.wait()
    assert other <= fc.cores - 0.6, other
    assert own >= other + 0.4, (own, other)


def test_the_training_config_checks_adapt_torch_threads(tmp_path):
    import yaml

    from experiments.training.train import load_config
    from wpmpc_gym.config import ConfigError

    cfg = yaml.safe_load((ROOT / "configs/ppo/ppo.yaml").read_text())
    assert cfg["wpmpc"]["adapt_torch_threads"] is True  # the shipped trainer adapts
    cfg["wpmpc"]["adapt_torch_threads"] = "yes"
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(cfg))
    with pytest.raises(ConfigError, match="adapt_torch_threads must be true or false"):
        load_config(p)
