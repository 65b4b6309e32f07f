"""The 3D view: frames, the vehicle drawn where it is with its attitude, human mode, videos."""

import math
import os
import shutil
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import wpmpc_gym  # noqa: F401
from wpmpc_gym.config import EnvConfig
from wpmpc_gym.mission import Mission
from wpmpc_gym.render3d import FRONT, Frame, SceneRenderer


def _frame(position, yaw=0.0, thrust=(0.0, 0.0, 9.81)):
    q = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    return Frame(trail=np.array([position]), quaternion=q, thrust_n=np.array(thrust), time_s=0.0,
                 speed_m_s=0.0, waypoint_index=1, last_reached=False, clearance_m=math.inf, clipped=False)


def _mission(obstacle=None):
    cfg = EnvConfig(waypoints_m=((0, 0, 0), (10, 0, 0), (10, 10, 0)), obstacle=obstacle)
    return Mission.from_config(cfg), cfg


@pytest.mark.parametrize("yaw", [0.0, math.pi / 2, math.pi])
def test_the_front_arm_is_drawn_where_the_attitude_puts_it(yaw):
    mission, cfg = _mission()
    r = SceneRenderer(mission, cfg)
    p = np.array([5.0, 3.0, 0.0])
    img = r.draw(_frame(p, yaw))
    assert img.shape == (600, 800, 3) and img.dtype == np.uint8
    L = cfg.vehicle.arm_length_m * r.vehicle_scale
    front = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    x, y = np.round(r.project(p + 0.6 * L * front)[0]).astype(int)
    patch = img[y - 1:y + 2, x - 1:x + 2].reshape(-1, 3)
    assert any(np.abs(c.astype(int) - FRONT).max() <= 10 for c in patch), patch
    # and not where the back arm is
    bx, by = np.round(r.project(p - 0.6 * L * front)[0]).astype(int)
    back = img[by - 1:by + 2, bx - 1:bx + 2].reshape(-1, 3)
    assert not any(np.abs(c.astype(int) - FRONT).max() <= 10 for c in back)


def test_the_obstacle_faces_turned_to_the_camera_are_shaded_and_drawn():
    mission, cfg = _mission({"box_min_m": [4, -1, -1], "box_max_m": [6, 1, 1]})
    r = SceneRenderer(mission, cfg)
    img = r.draw(_frame(np.array([0.0, 0.0, 0.0])))
    x, y = np.round(r.project(np.array([[5.0, 0.0, 0.0]]))[0]).astype(int)
    c = img[y, x].astype(int)
    assert c[0] > c[1] + 40 and c[0] > c[2] + 40  # red-ish: an obstacle face
    visible = sum(float(n @ (r.eye - f.mean(0))) > 0 for f, n in zip(r.faces, r.face_normals))
    assert len(r.faces) == 6 and visible == 3  # from above a corner: three faces


def test_rendering_an_episode_through_the_env():
    env = gym.make("WaypointQuad-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frames = [env.render()]
    for _ in range(5):
        env.step(np.array([0.5, 0.1, 10.0]))
        frames.append(env.render())
    assert all(f.shape == (600, 800, 3) for f in frames)
    assert np.any(frames[0] != frames[-1])  # the vehicle moved
    with pytest.raises(gym.error.ResetNeeded):
        gym.make("WaypointQuad-v0", render_mode="rgb_array").render()


def test_record_video_writes_an_mp4(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make("WaypointQuad-v0", render_mode="rgb_array", time_limit_s=2.0),
                      str(tmp_path), episode_trigger=lambda k: True, disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        *_, term, trunc, _ = env.step(np.array([0.2, 0.0, 10.0]))
        done = term or trunc
    env.close()
    mp4 = list(tmp_path.glob("*.mp4"))
    assert len(mp4) == 1 and mp4[0].stat().st_size > 1000


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="needs xvfb-run (Debian's xvfb)")
def test_human_mode_opens_a_window_under_a_virtual_display():
    pytest.importorskip("pygame")
    code = ("import os, gymnasium as gym, numpy as np, wpmpc_gym, pygame\n"
            "env = gym.make('WaypointQuad-v0', render_mode='human', time_limit_s=0.5)\n"
            "env.reset(seed=0)\n"
            "for _ in range(3): env.step(np.array([0.0, 0.0, 9.81]))\n"
            "print(pygame.display.get_driver(), pygame.display.get_surface().get_size())\n"
            "env.close()\n")
    env = {k: v for k, v in os.environ.items() if k not in ("SDL_VIDEODRIVER", "DISPLAY")}
    out = subprocess.run(["xvfb-run", "-a", sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split()[0] == "x11" and "(800, 600)" in out.stdout


def test_the_render_benchmark_runs_quick(tmp_path):
    from benchmarks.render import main

    assert main(["--quick", "--out", str(tmp_path / "b.md")]) == 0
    text = (tmp_path / "b.md").read_text()
    assert "render3d" in text and "RecordVideo" in text


@pytest.mark.slow
def test_side_by_side_video_and_failure_gallery(tmp_path):
    from experiments.evaluation.agent_spec import make_agent_factory
    from experiments.evaluation.runner import evaluate
    from experiments.evaluation.scenarios import load_scenarios
    from experiments.studies.videos import failure_gallery, record, side_by_side, write_video

    base, scenarios, _ = load_scenarios("configs/scenarios/ci.yaml")
    sc = scenarios[0]
    a, ep = record(base, sc, make_agent_factory("mpc", "daqp"))
    b, _ = record(base, sc, make_agent_factory("velocity"))
    frames = side_by_side({"mpc": a, "velocity": b})
    assert len(frames) == max(len(a), len(b)) == ep.metrics["steps"] + 1
    assert frames[0].shape == (480, 1280, 3)
    assert write_video(frames[:20], tmp_path / "v.mp4").stat().st_size > 1000
    assert write_video(frames[:20], tmp_path / "v.gif").stat().st_size > 1000
    eps = evaluate("configs/scenarios/ci.yaml", "mpc", "daqp", progress=False)
    from experiments.evaluation.html_report import outcome

    g = failure_gallery(eps, tmp_path / "g.png", "mpc")
    failed = [e for e in eps if outcome(e.metrics) != "success"]
    assert (g is not None) == bool(failed)
    if g is not None:
        from PIL import Image

        w, h = Image.open(g).size
        assert w == 400 * min(4, len(failed)) and h == 24 + 300 * -(-len(failed) // 4)
