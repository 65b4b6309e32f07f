"""The 3D view of an episode: numpy perspective projection, Pillow's C rasterizer.

``SceneRenderer(mission, cfg)`` frames the mission once (waypoints and obstacle: the camera does
not move during an episode, so a video does not jitter) and ``draw(frame)`` returns an
(H, W, 3) uint8 image of one instant:

* a perspective view from the south-west and above (azimuth -60 deg, elevation 28 deg): a ground
  grid (5 m), the obstacle's faces shaded by a fixed light (only the faces turned to the camera:
  the obstacle is convex), the waypoints numbered (reached: green, current: orange, next ones:
  blue), the current reference leg w(j-1) -> w(j), the trail flown so far, and the vehicle with its
  attitude: the four arms of the plus configuration (front arm red), the rotors, and the realized
  thrust vector. The vehicle is drawn enlarged (``vehicle_scale``, in the heads-up line) so that
  its attitude reads at the scale of the scene;
* a top view (X-Y, orthographic) in the upper right corner;
* a heads-up line: time, speed, waypoint, clearance, and whether the action was clipped.

Why not matplotlib: a 3D matplotlib frame costs ~100-200 ms; this costs a few milliseconds
(``python -m benchmarks.render`` measures both). Nothing here touches matplotlib, so the
caller's matplotlib state is untouched by construction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageDraw, ImageFont

#: Colours (RGB).
SKY, GRID, TRAIL, LEG = (246, 248, 252), (214, 220, 230), (31, 90, 200), (245, 140, 20)
REACHED, CURRENT, AHEAD = (40, 160, 70), (245, 140, 20), (60, 90, 200)
OBSTACLE, ARM, FRONT, ROTOR, THRUST = (205, 70, 60), (30, 30, 30), (220, 30, 30), (60, 60, 60), (150, 40, 200)
HUD_BG, HUD_FG = (30, 34, 44), (240, 240, 240)


@dataclass(frozen=True)
class Frame:
    """One instant to draw, frame G, SI units.

    trail: (k, 3) positions flown so far, m (the last is the vehicle's). quaternion: [w, x, y, z]
    B -> G. thrust_n: realized thrust vector, N. waypoint_index: j of the current waypoint (0-based).
    """

    trail: np.ndarray
    quaternion: np.ndarray
    thrust_n: np.ndarray
    time_s: float
    speed_m_s: float
    waypoint_index: int
    last_reached: bool
    clearance_m: float
    clipped: bool


def rotation(q: np.ndarray) -> np.ndarray:
    """The rotation matrix B -> G of a unit quaternion [w, x, y, z]."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


class SceneRenderer:
    """Draws frames of one mission (module docstring).

    Args: mission (``wpmpc_gym.mission.Mission``), cfg (its ``EnvConfig``), size (W, H) pixels.
    """

    AZIMUTH_DEG, ELEVATION_DEG, FOV_DEG = -60.0, 28.0, 45.0

    def __init__(self, mission, cfg, size: tuple[int, int] = (800, 600)):
        self.mission, self.cfg = mission, cfg
        self.W, self.H = int(size[0]), int(size[1])
        w = np.asarray(mission.waypoints, dtype=float)
        pts = [w]
        self.faces: list[np.ndarray] = []
        self.face_normals = np.zeros((0, 3))
        shapes = getattr(mission, "obstacles", ()) or (() if mission.obstacle is None else (mission.obstacle,))
        for ob in shapes:  # every obstacle of the mission
            pts.append(ob.vertices)
            polys, normals = ob.face_polygons()
            self.faces += list(polys)
            self.face_normals = np.vstack([self.face_normals, normals])
        if shapes:
            self.obstacle_centre = np.vstack([ob.vertices for ob in shapes]).mean(axis=0)
        allp = np.vstack(pts)
        lo, hi = allp.min(0) - 1.0, allp.max(0) + 1.0
        self.centre = 0.5 * (lo + hi)
        radius = max(0.5 * float(np.linalg.norm(hi - lo)), 2.0)
        az, el = math.radians(self.AZIMUTH_DEG), math.radians(self.ELEVATION_DEG)
        back = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        dist = radius / math.tan(math.radians(self.FOV_DEG) / 2.0) * 1.05
        self.eye = self.centre + dist * back
        fwd = -back
        right = np.cross(fwd, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, fwd)
        self.view = np.vstack([right, up, fwd])  # rows: camera axes in G
        self.focal = 0.5 * min(self.W, self.H) / math.tan(math.radians(self.FOV_DEG) / 2.0)
        self.cx, self.cy = self.W / 2.0, self.H / 2.0
        self.ground_z = lo[2]
        self.lo, self.hi = lo, hi
        # zoom and centre so that the scene's box fills the frame (above the heads-up line)
        corners = np.array([[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1]) for c in (lo[2], hi[2])])
        px = self.project(corners)
        span = np.maximum(px.max(0) - px.min(0), 1.0)
        zoom = min(0.92 * self.W / span[0], 0.86 * (self.H - 20) / span[1])
        self.focal *= zoom
        px = self.project(corners)
        self.cx += self.W / 2.0 - 0.5 * (px[:, 0].min() + px[:, 0].max())
        self.cy += (self.H - 20) / 2.0 - 0.5 * (px[:, 1].min() + px[:, 1].max())
        self.vehicle_scale = max(1.0, 0.06 * radius / cfg.vehicle.arm_length_m)
        self.light = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
        self.font = ImageFont.load_default()
        self._background = self._draw_background()

    # ------------------------------------------------------------------ projection
    def project(self, p: np.ndarray) -> np.ndarray:
        """Pixel coordinates (k, 2) [x right, y down] of points p (k, 3) in G; NaN behind the camera."""
        c = (np.atleast_2d(p) - self.eye) @ self.view.T
        z = c[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            x = self.cx + self.focal * c[:, 0] / z
            y = self.cy - self.focal * c[:, 1] / z
        out = np.stack([x, y], axis=1)
        out[z < 0.1] = np.nan
        return out

    def depth(self, p: np.ndarray) -> np.ndarray:
        return (np.atleast_2d(p) - self.eye) @ self.view[2]

    # ------------------------------------------------------------------ static layers
    def _draw_background(self) -> Image.Image:
        img = Image.new("RGB", (self.W, self.H), SKY)
        d = ImageDraw.Draw(img)
        step = 5.0
        x0, x1 = math.floor(self.lo[0] / step) * step, math.ceil(self.hi[0] / step) * step
        y0, y1 = math.floor(self.lo[1] / step) * step, math.ceil(self.hi[1] / step) * step
        z = self.ground_z
        for x in np.arange(x0, x1 + 1e-9, step):
            self._line(d, np.array([[x, y0, z], [x, y1, z]]), GRID, 1)
        for y in np.arange(y0, y1 + 1e-9, step):
            self._line(d, np.array([[x0, y, z], [x1, y, z]]), GRID, 1)
        return img

    def _line(self, d: ImageDraw.ImageDraw, pts: np.ndarray, colour, width: int) -> None:
        px = self.project(pts)
        ok = np.all(np.isfinite(px), axis=1)
        if ok.sum() >= 2:
            d.line([tuple(p) for p in px[ok]], fill=colour, width=width)

    def _obstacle(self, d: ImageDraw.ImageDraw) -> None:
        for poly, n in zip(self.faces, self.face_normals):
            if float(n @ (self.eye - poly.mean(axis=0))) <= 0:
                continue  # turned away from the camera
            shade = 0.45 + 0.55 * max(0.0, float(n @ self.light))
            colour = tuple(int(c * shade) for c in OBSTACLE)
            px = self.project(poly)
            if np.all(np.isfinite(px)):
                d.polygon([tuple(p) for p in px], fill=colour, outline=(90, 25, 20))

    def _vehicle(self, d: ImageDraw.ImageDraw, f: Frame) -> None:
        p = f.trail[-1]
        R = rotation(np.asarray(f.quaternion, dtype=float))
        L = self.cfg.vehicle.arm_length_m * self.vehicle_scale
        ends = p + L * np.array([R[:, 0], -R[:, 0], R[:, 1], -R[:, 1]])  # front, back, left, right
        for k, e in enumerate(ends):
            self._line(d, np.array([p, e]), FRONT if k == 0 else ARM, 3)
        rpx = self.project(ends)
        rr = max(2.0, 0.35 * self.focal * L / max(float(self.depth(p)[0]), 1e-3))
        for q in rpx:
            if np.all(np.isfinite(q)):
                d.ellipse([q[0] - rr, q[1] - rr, q[0] + rr, q[1] + rr], outline=ROTOR, width=2)
        weight = self.cfg.vehicle.mass_kg * self.cfg.vehicle.gravity_m_s2
        tip = p + 2.0 * L * np.asarray(f.thrust_n, dtype=float) / weight
        self._line(d, np.array([p, tip]), THRUST, 2)

    def _top_view(self, img: Image.Image, f: Frame) -> None:
        w_px = int(0.28 * self.W)
        span = np.maximum(self.hi[:2] - self.lo[:2], 1e-6)
        s = (w_px - 12) / float(span.max())
        h_px = int(span[1] * s) + 12
        x0, y0 = self.W - w_px - 6, 6
        d = ImageDraw.Draw(img)
        d.rectangle([x0, y0, x0 + w_px, y0 + h_px], fill=(255, 255, 255), outline=(150, 150, 160))

        def to_px(xy: np.ndarray) -> list[tuple[float, float]]:
            q = np.atleast_2d(xy)[:, :2]
            return [(x0 + 6 + (a - self.lo[0]) * s, y0 + h_px - 6 - (b - self.lo[1]) * s) for a, b in q]

        from .render import obstacle_outline

        for ob in getattr(self.mission, "obstacles", ()) or ((self.mission.obstacle,) if self.mission.obstacle else ()):
            d.polygon(to_px(obstacle_outline(ob.vertices, (0, 1))), fill=(235, 150, 140), outline=OBSTACLE)
        d.line(to_px(self.mission.waypoints), fill=(120, 120, 120), width=1)
        if len(f.trail) >= 2:
            d.line(to_px(f.trail), fill=TRAIL, width=2)
        for q in to_px(self.mission.waypoints):
            d.ellipse([q[0] - 2, q[1] - 2, q[0] + 2, q[1] + 2], fill=(60, 60, 60))
        v = to_px(f.trail[-1])[0]
        d.ellipse([v[0] - 3, v[1] - 3, v[0] + 3, v[1] + 3], fill=FRONT)
        d.text((x0 + 4, y0 + 2), "top (X-Y)", fill=(90, 90, 90), font=self.font)

    # ------------------------------------------------------------------ a frame
    def draw(self, f: Frame) -> np.ndarray:
        """(H, W, 3) uint8 image of the instant ``f``."""
        img = self._background.copy()
        d = ImageDraw.Draw(img)
        w = np.asarray(self.mission.waypoints, dtype=float)
        q = len(w)
        j = int(f.waypoint_index)
        self._line(d, w, (170, 175, 190), 1)  # the route
        if j >= 1:
            self._line(d, w[j - 1:j + 1], LEG, 3)  # the reference leg flown now
        trail = np.asarray(f.trail, dtype=float)
        behind = near = trail[:0]
        if self.faces:
            dep = self.depth(trail)
            cut = float(self.depth(self.obstacle_centre)[0])
            behind, near = trail[dep >= cut], trail[dep < cut]
        # the trail behind the obstacle, the obstacle, then what is in front of it
        if self.faces and len(behind) >= 2:
            self._line(d, behind, TRAIL, 2)
        vehicle_in_front = not self.faces or float(self.depth(trail[-1])[0]) < \
            float(self.depth(self.obstacle_centre)[0])
        if not vehicle_in_front:
            self._vehicle(d, f)
        self._obstacle(d)
        self._line(d, near if self.faces else trail, TRAIL, 2)
        for k, p in enumerate(self.project(w)):
            if not np.all(np.isfinite(p)):
                continue
            reached = k < j or (k == q - 1 and f.last_reached)
            colour = REACHED if reached else CURRENT if k == j else AHEAD
            d.ellipse([p[0] - 5, p[1] - 5, p[0] + 5, p[1] + 5], fill=colour, outline=(20, 20, 20))
            d.text((p[0] + 7, p[1] - 12), str(k + 1), fill=(20, 20, 20), font=self.font)
        if vehicle_in_front:
            self._vehicle(d, f)
        self._top_view(img, f)
        clearance = "-" if not math.isfinite(f.clearance_m) else f"{f.clearance_m:.2f} m"
        hud = (f"t {f.time_s:5.1f} s   speed {f.speed_m_s:4.2f} m/s   waypoint {min(j + 1, q)}/{q}"
               f"{' (held)' if f.last_reached else ''}   clearance {clearance}   "
               f"{'ACTION CLIPPED' if f.clipped else 'action in box'}   vehicle x{self.vehicle_scale:.0f}")
        d.rectangle([0, self.H - 20, self.W, self.H], fill=HUD_BG)
        d.text((8, self.H - 16), hud, fill=HUD_FG, font=self.font)
        return np.asarray(img, dtype=np.uint8)
