"""Videos and pictures of evaluated missions: agents side by side, failure galleries.

    python -m experiments.videos --scenarios paper_trajectories --filter trajectory=traj1,speed=3.0,disturbance=none \\
        --agent mpc --agent results/ppo/seed1 --out results/videos/traj1.mp4

* ``record(base, scenario, factory)``: the frames (``render_mode="rgb_array"``, the 3D view of
  ``wpmpc_gym.render3d``) of one agent flying one mission, plus its Episode;
* ``side_by_side(panels)``: one video frame per control step, one panel per agent, the same
  mission, time-synchronized (a panel whose episode ended first holds its last frame);
* ``write_video(frames, path)``: an .mp4 (H.264 through imageio-ffmpeg) or an animated .gif;
* ``failure_gallery(episodes, path)``: a grid of the failed missions' 3D views (the path flown
  and where it ended), one image per agent.

``experiments.studies.compare --videos K`` uses them for the K held-out missions where the agents'
outcomes differ most.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ..evaluation.agent_spec import AgentFactory, make_agent_factory
from ..evaluation.runner import Episode, fly
from ..evaluation.scenarios import Scenario, load_scenarios

#: Size of one panel in the side-by-side videos and galleries, pixels (W, H).
PANEL = (640, 480)


def record(base: Path | None, sc: Scenario, factory: AgentFactory) -> tuple[list[np.ndarray], Episode]:
    """Fly one mission with rendering on: (frames at every control instant, the Episode)."""
    frames: list[np.ndarray] = []

    class _Recording(gym.Wrapper):
        def reset(self, **kw):
            out = self.env.reset(**kw)
            frames.append(np.asarray(self.env.render()))
            return out

        def step(self, action):
            out = self.env.step(action)
            frames.append(np.asarray(self.env.render()))
            return out

    ep = fly(base, sc, factory, render_mode="rgb_array", wrap=_Recording)
    return frames, ep


def _label(img: np.ndarray, text: str) -> np.ndarray:
    im = Image.fromarray(img).resize(PANEL, Image.Resampling.BILINEAR)
    d = ImageDraw.Draw(im)
    d.rectangle([0, 0, PANEL[0], 18], fill=(255, 255, 255))
    d.text((6, 3), text, fill=(0, 0, 0), font=ImageFont.load_default())
    return np.asarray(im)


def side_by_side(panels: dict[str, list[np.ndarray]]) -> list[np.ndarray]:
    """Time-synchronized frames, one panel per agent (label on top), left to right."""
    n = max(len(f) for f in panels.values())
    out = []
    for k in range(n):
        row = [_label(f[min(k, len(f) - 1)], name + ("" if k < len(f) else "  (ended)"))
               for name, f in panels.items()]
        out.append(np.hstack(row))
    return out


def write_video(frames: list[np.ndarray], path: str | Path, fps: int = 10) -> Path:
    """An .mp4 (H.264, imageio-ffmpeg) or, for a .gif path, an animated GIF at half the size and
    half the frame rate (every second frame), so that it stays a few MB."""
    import imageio.v2 as imageio

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    if p.suffix == ".gif":
        small = [np.asarray(Image.fromarray(f).resize((f.shape[1] // 2, f.shape[0] // 2), Image.Resampling.BILINEAR))
                 for f in frames[::2]]
        imageio.mimsave(p, cast(Any, small),  # cast: imageio's stubs name the frame type differently by release
                        duration=2000.0 / fps, loop=0)
    else:
        imageio.mimsave(p, cast(Any, frames), fps=fps,
                        codec="libx264", quality=6, macro_block_size=16)
    return p


def failure_gallery(episodes: list[Episode], path: str | Path, title: str, limit: int = 16) -> Path | None:
    """A grid of the failed missions' 3D views (the path flown, the vehicle where it ended, level);
    None when no mission failed."""
    from wpmpc_gym.render3d import Frame, SceneRenderer

    from ..evaluation.html_report import outcome

    failed = [e for e in episodes if outcome(e.metrics) != "success"][:limit]
    if not failed:
        return None
    cols = min(4, len(failed))
    rows = math.ceil(len(failed) / cols)
    tile = (400, 300)
    sheet = Image.new("RGB", (cols * tile[0], rows * tile[1] + 24), (255, 255, 255))
    d = ImageDraw.Draw(sheet)
    d.text((8, 6), f"{title}: {len(failed)} failed mission(s) shown", fill=(0, 0, 0), font=ImageFont.load_default())
    for k, e in enumerate(failed):
        r = SceneRenderer(e.mission, e.config, size=tile)
        m = e.metrics
        img = r.draw(Frame(trail=e.path, quaternion=np.array([1.0, 0, 0, 0]), thrust_n=np.zeros(3),
                           time_s=float(m.get("steps", len(e.path) - 1)) * e.config.control_period_s,
                           speed_m_s=0.0, waypoint_index=min(int(m["waypoints_reached"]), len(e.mission.waypoints) - 1),
                           last_reached=False, clearance_m=math.inf, clipped=False))
        im = Image.fromarray(img)
        ImageDraw.Draw(im).text((4, 4), f"{e.scenario.name} | seed {e.scenario.seed}: {outcome(m)}",
                                fill=(180, 0, 0), font=ImageFont.load_default())
        sheet.paste(im, ((k % cols) * tile[0], 24 + (k // cols) * tile[1]))
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(p)
    return p


def _matches(sc: Scenario, filt: dict[str, str]) -> bool:
    return all(sc.labels.get(k) == v for k, v in filt.items())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="wpmpc-videos", description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", required=True, help="scenario set (a file or a shipped name)")
    ap.add_argument("--filter", default="", help="axis=label,... picking one scenario (default: the first)")
    ap.add_argument("--seed", type=int, default=None, help="the scenario's seed (sets with seed ranges)")
    ap.add_argument("--agent", action="append", required=True, help="agent spec, repeatable (one panel each)")
    ap.add_argument("--mpc", action="append", default=[], metavar="KEY=VALUE",
                    help="MPC override for the mpc agents (YAML value), e.g. avoidance=predictive; repeatable")
    ap.add_argument("--out", required=True, help="the .mp4 or .gif to write")
    ap.add_argument("--overwrite", action="store_true", help="replace an existing file")
    args = ap.parse_args(argv)
    from wpmpc_gym.config import ConfigError
    from wpmpc_gym.files import FileFormatError, check_new_file

    try:
        check_new_file(args.out, args.overwrite)
        filt = dict(kv.split("=", 1) for kv in args.filter.split(",") if kv)
        base, scenarios, _ = load_scenarios(args.scenarios)
        pick = [s for s in scenarios if _matches(s, filt) and (args.seed is None or s.seed == args.seed)]
        if not pick:
            raise ConfigError(f"no scenario of {args.scenarios!r} matches {args.filter!r} (seed {args.seed})")
        from ..evaluation.evaluate import _key_values
        from ..evaluation.html_report import outcome

        mpc = _key_values(args.mpc)
        panels = {}
        for spec in args.agent:
            frames, ep = record(base, pick[0], make_agent_factory(spec, mpc_overrides=mpc or None))
            shown = spec + "".join(f" {k}={v}" for k, v in mpc.items()) if spec == "mpc" else spec
            panels[f"{shown}: {outcome(ep.metrics)}"] = frames
    except (ConfigError, FileFormatError, ValueError) as exc:
        ap.error(str(exc))
    path = write_video(side_by_side(panels), args.out)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB, {max(len(f) for f in panels.values())} frames)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
