"""The real world's imperfections, each off by default: vehicle randomization, wind, sensor noise
and latency.

Four config fields of ``EnvConfig`` (``wpmpc_gym.config``), parsed and checked here:

* ``vehicle_randomization`` (mission key): ``{field: [lo, hi]}``, each a factor on the config's
  vehicle drawn uniformly per episode for the fields of ``RANDOMIZABLE`` (inertia: one factor
  for its three axes). The drawn vehicle flies; the agents' models, the thrust box and the
  normalized action map's centre (the nominal hover thrust) stay the config's. The drawn values
  are in the reset info, never in the observation.
* ``wind`` (mission key): ``{mean_m_s: [x, y, z]}`` or ``{mean_speed_m_s: [lo, hi]}`` (a speed
  drawn per episode, in a random horizontal direction), plus ``turbulence`` ("none", "light",
  "moderate", "severe") and ``altitude_m`` (the height the turbulence scales are taken at). The
  air acts through the vehicle's body drag, ``vehicle.drag_coefficients_n_s_m`` = diag(D) in B:
  f_G = -R D R^T (v_G - w_G), inside the compiled physics at every RK4 stage (``dynamics.py``).
  The turbulence is the Dryden model of MIL-F-8785C at low altitude (below), sampled exactly
  at the control period and held over it.
* ``sensor_noise`` (construction, like the rest of the sensor and vehicle model: an agent
  built from the env's config knows its specification): Gaussian white noise plus a bias drawn per episode, on the
  position, velocity, attitude (a rotation vector, rad) and body rates the observation is built
  from (both layouts, and every derived entry: the vector to the obstacle, the leg errors). The
  truth stays in ``info`` (``position``, ``velocity``). ``"nominal"`` is ``NOMINAL_NOISE``;
  ``{scale: 2}`` doubles it; ``{std: {...}, bias_std: {...}}`` per channel.
* ``push_force_n`` (mission key): a constant horizontal force of this size (N) in a direction
  drawn per episode, added to the mission's f_d (the robustness grid's push axis; the last draw).
* ``action_delay_steps`` / ``observation_delay_steps`` (construction): the action applied d
  control steps late (the hover thrust before the first d), the observation d steps old.

Every random draw comes from the episode's generator, after the mission's and the start noise's
and only for the features that are on, so that turning a feature on never changes another's
draws and the defaults leave every committed episode unchanged; the per-step noise and the
turbulence come from per-vehicle streams seeded from it (``splitmix64``), so that a batched env
reproduces the single env vehicle for vehicle.

## Dryden turbulence (MIL-F-8785C; the form of MATLAB's "Dryden Wind Turbulence Model" block)
With h the altitude in feet (clamped to [10, 1000]) and W20 the wind speed at 20 ft of the
class (light 15 kn, moderate 30 kn, severe 45 kn: ``TURBULENCE_W20_M_S``):

    L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2,
    sigma_w = 0.1 W20,  sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4,

and the one-sided power spectral densities (per rad/s) in temporal frequency at airspeed V

    Phi_u(w) = sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u w / V)^2),
    Phi_v(w) = sigma_v^2 (L_v / (pi V)) (1 + 3 (L_v w / V)^2) / (1 + (L_v w / V)^2)^2,

Phi_w as Phi_v with L_w, sigma_w (each integrates to sigma^2 over w in [0, inf)): the first-order
and second-order shaping filters driven by white noise, discretized exactly (Van Loan), so the
samples have the continuous process's statistics; each episode starts in the stationary
distribution. u is along the mean wind's horizontal direction (a direction drawn per episode when
the mean is zero), v horizontal across it, w vertical. V, the speed the frozen field passes the
vehicle at, is taken constant per episode: V = max(sqrt(|w_mean|^2 + v_ref^2), 1 m/s), the
airspeed of a vehicle flying its route at v_ref, rounded to 0.1 m/s (a documented simplification:
the field's time scale then does not follow the vehicle's speed within an episode).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from .config import ConfigError, VehicleConfig, is_real, provide

#: The VehicleConfig fields ``vehicle_randomization`` may scale.
RANDOMIZABLE = ("mass_kg", "inertia_kg_m2", "arm_length_m", "motor_time_constant_s",
                "max_rotor_speed_rpm", "thrust_coefficient_n_s2", "torque_coefficient_n_m_s2")
#: W20 of MIL-HDBK-1797's low-altitude classes (15, 30, 45 knots), m/s.
TURBULENCE_W20_M_S = {"none": 0.0, "light": 7.717, "moderate": 15.433, "severe": 23.150}
#: Sensor noise channels, in the order of the measured-state vector (3 entries each).
NOISE_CHANNELS = ("position_m", "velocity_m_s", "attitude_rad", "body_rate_rad_s")
#: "nominal" sensor noise: std of the white part per channel; the bias has half of it (chosen:
#: the order of a GNSS-free motion-capture / VIO estimate and a MEMS gyro).
NOMINAL_NOISE = {"position_m": 0.02, "velocity_m_s": 0.05, "attitude_rad": 0.01, "body_rate_rad_s": 0.02}
NOMINAL_BIAS_FRACTION = 0.5
#: Most control steps of action or observation delay.
MAX_DELAY_STEPS = 3
#: Floor of the turbulence's frozen-field speed V (m/s): the Dryden forms need V > 0.
MIN_AIRSPEED_M_S = 1.0
FT = 0.3048


# ----------------------------------------------------------------------------- parsed forms


@dataclass(frozen=True)
class Randomization:
    """Per-episode factor ranges on the vehicle: ((field, lo, hi), ...) in ``RANDOMIZABLE`` order."""

    ranges: tuple[tuple[str, float, float], ...]

    def draw(self, rng: np.random.Generator, vehicle: VehicleConfig) -> tuple[VehicleConfig, dict]:
        """The episode's vehicle and the drawn values {field: value} (one uniform draw per field,
        in ``RANDOMIZABLE`` order)."""
        changes = self.draw_values(rng, vehicle)
        return dataclasses.replace(vehicle, **changes), changes

    def draw_values(self, rng: np.random.Generator, vehicle: VehicleConfig) -> dict[str, Any]:
        """The drawn values {field: value} alone (``draw`` without building the config)."""
        return self.at(vehicle, [float(rng.uniform(lo, hi)) for _, lo, hi in self.ranges])

    def at(self, vehicle: VehicleConfig, factors: list[float]) -> dict[str, Any]:
        """{field: value} of ``vehicle`` with each range's field scaled by its factor (in order)."""
        changes: dict[str, Any] = {}
        for (name, _, _), k in zip(self.ranges, factors):
            v = getattr(vehicle, name)
            changes[name] = tuple(k * x for x in v) if isinstance(v, tuple) else k * v
        return changes

    def param_row(self, nominal: np.ndarray, changes: dict[str, Any]) -> np.ndarray:
        """The (13,) parameter row (``vehicle.param_vector``) of the nominal row with ``changes``."""
        from .vehicle import P_ARM, P_JX, P_KF, P_KT, P_MASS, P_TAU, P_WMAX

        row = nominal.copy()
        cols = {"mass_kg": P_MASS, "arm_length_m": P_ARM, "motor_time_constant_s": P_TAU,
                "thrust_coefficient_n_s2": P_KF, "torque_coefficient_n_m_s2": P_KT}
        for name, v in changes.items():
            if name == "inertia_kg_m2":
                row[P_JX:P_JX + 3] = v
            elif name == "max_rotor_speed_rpm":
                row[P_WMAX] = v * 2.0 * math.pi / 60.0
            else:
                row[cols[name]] = v
        return row


@dataclass(frozen=True)
class Wind:
    """Mean wind (fixed, or a speed range in a random horizontal direction) and turbulence."""

    mean_m_s: tuple[float, float, float]
    mean_speed_m_s: tuple[float, float] | None
    turbulence: str
    altitude_m: float

    @property
    def turbulent(self) -> bool:
        return TURBULENCE_W20_M_S[self.turbulence] > 0


@dataclass(frozen=True)
class SensorNoise:
    """Std of the white noise and of the per-episode bias, (12,) each: position, velocity,
    attitude (rotation vector), body rates, 3 axes each."""

    std: tuple[float, ...]
    bias_std: tuple[float, ...]


def _range(v: Any, name: str, positive: bool = True) -> tuple[float, float]:
    if not (isinstance(v, (list, tuple)) and len(v) == 2 and all(is_real(x) and math.isfinite(x) for x in v)
            and v[0] <= v[1] and (not positive or v[0] > 0) and (positive or v[0] >= 0)):
        raise ConfigError(f"{name} must be a range [lo, hi] with {'0 <' if positive else '0 <='} lo <= hi, "
                          f"got {v!r}")
    return float(v[0]), float(v[1])


def parse_randomization(d: Any) -> Randomization | None:
    """``vehicle_randomization`` as data; None when empty."""
    if d is None:
        return None
    if not isinstance(d, Mapping):
        raise ConfigError(f"vehicle_randomization must be a mapping {{field: [lo, hi]}} of factors, got {d!r}")
    bad = sorted(set(d) - set(RANDOMIZABLE))
    if bad:
        raise ConfigError(f"vehicle_randomization cannot scale {bad}; it scales {list(RANDOMIZABLE)}")
    ranges = []
    for name in RANDOMIZABLE:
        if name in d:
            lo, hi = _range(d[name], f"vehicle_randomization.{name}")
            ranges.append((name, lo, hi))
    return Randomization(tuple(ranges)) if ranges else None


def parse_wind(d: Any) -> Wind | None:
    if d is None:
        return None
    if not isinstance(d, Mapping):
        raise ConfigError(f"wind must be a mapping (mean_m_s or mean_speed_m_s, turbulence, altitude_m), got {d!r}")
    known = ("mean_m_s", "mean_speed_m_s", "turbulence", "altitude_m")
    bad = sorted(set(d) - set(known))
    if bad:
        raise ConfigError(f"unknown wind key(s) {bad}; known: {list(known)}")
    if "mean_m_s" in d and "mean_speed_m_s" in d:
        raise ConfigError("give wind.mean_m_s (a fixed vector) or wind.mean_speed_m_s (a range, random "
                          "horizontal direction), not both")
    mean = d.get("mean_m_s", (0.0, 0.0, 0.0))
    if not (isinstance(mean, (list, tuple)) and len(mean) == 3 and all(is_real(x) and math.isfinite(x)
                                                                       for x in mean)):
        raise ConfigError(f"wind.mean_m_s must be 3 finite numbers (m/s, G), got {mean!r}")
    speed = _range(d["mean_speed_m_s"], "wind.mean_speed_m_s", positive=False) if "mean_speed_m_s" in d else None
    turb = d.get("turbulence", "none")
    if not isinstance(turb, str) or turb not in TURBULENCE_W20_M_S:
        raise ConfigError(f"wind.turbulence must be one of {list(TURBULENCE_W20_M_S)}, got {turb!r}")
    alt = d.get("altitude_m", 5.0)
    if not (is_real(alt) and math.isfinite(alt) and alt > 0):
        raise ConfigError(f"wind.altitude_m must be a finite number > 0, got {alt!r}")
    return Wind(tuple(float(x) for x in mean), speed, turb, float(alt))  # type: ignore[arg-type]


def parse_sensor_noise(d: Any) -> SensorNoise | None:
    if d is None:
        return None
    if d == "nominal":
        d = {}
    if not isinstance(d, Mapping):
        raise ConfigError(f"sensor_noise must be \"nominal\" or a mapping (scale, std, bias_std), got {d!r}")
    bad = sorted(set(d) - {"scale", "std", "bias_std"})
    if bad:
        raise ConfigError(f"unknown sensor_noise key(s) {bad}; known: ['bias_std', 'scale', 'std']")
    scale = d.get("scale", 1.0)
    if not (is_real(scale) and math.isfinite(scale) and scale >= 0):
        raise ConfigError(f"sensor_noise.scale must be a finite number >= 0, got {scale!r}")

    def channels(part: str, default: dict) -> tuple[float, ...]:
        given = d.get(part, {})
        if not isinstance(given, Mapping) or set(given) - set(NOISE_CHANNELS):
            raise ConfigError(f"sensor_noise.{part} must map channels {list(NOISE_CHANNELS)} to std "
                              f"values, got {given!r}")
        out = []
        for c in NOISE_CHANNELS:
            s = given.get(c, default[c])
            if not (is_real(s) and math.isfinite(s) and s >= 0):
                raise ConfigError(f"sensor_noise.{part}.{c} must be a finite number >= 0, got {s!r}")
            out += [float(s) * scale] * 3
        return tuple(out)

    std = channels("std", NOMINAL_NOISE)
    bias = channels("bias_std", {c: NOMINAL_BIAS_FRACTION * NOMINAL_NOISE[c] for c in NOISE_CHANNELS})
    return SensorNoise(std, bias)


def check_delay(v: Any, name: str) -> None:
    if not (isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= MAX_DELAY_STEPS):
        raise ConfigError(f"{name} must be an int in [0, {MAX_DELAY_STEPS}] (control steps), got {v!r}")


_PARSED: dict[tuple[str, str], Any] = {}


def _memo(parse):
    """``parse`` memoized on the repr of its (plain-data) input: random missions re-validate the
    config at every reset, and these fields rarely change between episodes."""
    def wrapped(d: Any) -> Any:
        key = (parse.__name__, repr(d))
        if key not in _PARSED:
            if len(_PARSED) > 4096:
                _PARSED.clear()
            _PARSED[key] = parse(d)
        return _PARSED[key]
    return wrapped


provide("parse_randomization", _memo(parse_randomization))
provide("parse_wind", _memo(parse_wind))
provide("parse_sensor_noise", _memo(parse_sensor_noise))
provide("check_delay", check_delay)


# ----------------------------------------------------------------------------- Dryden


def dryden_scales(turbulence: str, altitude_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(L_u, L_v, L_w) in m and (sigma_u, sigma_v, sigma_w) in m/s at ``altitude_m``."""
    h = min(max(altitude_m / FT, 10.0), 1000.0)
    base = 0.177 + 0.000823 * h
    Lu = h / base ** 1.2
    sw = 0.1 * TURBULENCE_W20_M_S[turbulence]
    su = sw / base ** 0.4
    return np.array([Lu, Lu, h]) * FT, np.array([su, su, sw])


def dryden_psd(omega: np.ndarray, L: float, sigma: float, V: float, longitudinal: bool) -> np.ndarray:
    """The one-sided PSD Phi(omega) ((m/s)^2 per rad/s) of a Dryden component (module docstring)."""
    x = L * np.asarray(omega) / V
    if longitudinal:
        return sigma ** 2 * (2 * L / (math.pi * V)) / (1 + x ** 2)
    return sigma ** 2 * (L / (math.pi * V)) * (1 + 3 * x ** 2) / (1 + x ** 2) ** 2


def _shaping_filter(L: float, sigma: float, V: float, longitudinal: bool):
    """Continuous (A, B, C) of the component's shaping filter, C scaled so that the stationary
    output variance under unit-intensity white noise is sigma^2 (the PSD's shape is the filter's:
    |C (jw - A)^-1 B|^2 is proportional to Phi)."""
    from scipy.linalg import solve_continuous_lyapunov

    b = L / V
    if longitudinal:  # 1 / (1 + b s)
        A, B, C = np.array([[-1.0 / b]]), np.array([[1.0]]), np.array([[1.0]])
    else:  # (1 + sqrt(3) b s) / (1 + b s)^2
        A = np.array([[0.0, 1.0], [-1.0 / b ** 2, -2.0 / b]])
        B = np.array([[0.0], [1.0]])
        C = np.array([[1.0 / b ** 2, math.sqrt(3.0) * b / b ** 2]])
    P = solve_continuous_lyapunov(A, -B @ B.T)
    var = float((C @ P @ C.T)[0, 0])
    return A, B, C * (sigma / math.sqrt(var)), P


def dryden_discrete(turbulence: str, altitude_m: float, V: float, T: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The five-state discrete turbulence model at sample time T: x+ = Ad x + Ld e, e ~ N(0, I5),
    (u, v, w) = C x; and Lp, a factor of the stationary covariance (x_0 = Lp e). Shapes (5, 5),
    (5, 5), (3, 5), (5, 5); block diagonal over u (1 state), v (2), w (2)."""
    from scipy.linalg import expm

    Ls, sig = dryden_scales(turbulence, altitude_m)
    Ad, Ld, Lp = np.zeros((5, 5)), np.zeros((5, 5)), np.zeros((5, 5))
    C = np.zeros((3, 5))
    k = 0
    for comp in range(3):
        A, B, Cc, P = _shaping_filter(Ls[comp], sig[comp], V, comp == 0)
        m = A.shape[0]
        # Van Loan: the discrete process noise covariance of unit-intensity white noise over T
        M = np.zeros((2 * m, 2 * m))
        M[:m, :m], M[:m, m:], M[m:, m:] = -A, B @ B.T, A.T
        E = expm(M * T)
        Adc = E[m:, m:].T
        Q = Adc @ E[:m, m:]
        Q = 0.5 * (Q + Q.T)
        Ad[k:k + m, k:k + m] = Adc
        Ld[k:k + m, k:k + m] = np.linalg.cholesky(Q + 1e-15 * np.eye(m))
        Lp[k:k + m, k:k + m] = np.linalg.cholesky(P + 1e-15 * np.eye(m))
        C[comp, k:k + m] = Cc
        k += m
    return Ad, Ld, C, Lp


# ----------------------------------------------------------------------------- random streams


@numba.njit(cache=True)
def splitmix64(state, v):
    """Advance the uint64 stream ``state[v]`` and return its next output (Steele et al.'s
    SplitMix64): a per-vehicle stream, cheap in compiled code."""
    s = state[v] + np.uint64(0x9E3779B97F4A7C15)
    state[v] = s
    z = s
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@numba.njit(cache=True)
def normal_pair(state, v):
    """Two independent N(0, 1) draws from stream v (Box-Muller on two 53-bit uniforms)."""
    u1 = ((splitmix64(state, v) >> np.uint64(11)) + np.uint64(1)) * (1.0 / 9007199254740993.0)
    u2 = (splitmix64(state, v) >> np.uint64(11)) * (1.0 / 9007199254740992.0)
    r = math.sqrt(-2.0 * math.log(u1))
    return r * math.cos(2.0 * math.pi * u2), r * math.sin(2.0 * math.pi * u2)


@numba.njit(cache=True)
def fill_normals(state, v, out):
    """out[:] = independent N(0, 1) draws from stream v."""
    n = out.shape[0]
    i = 0
    while i < n:
        a, b = normal_pair(state, v)
        out[i] = a
        if i + 1 < n:
            out[i + 1] = b
        i += 2


@numba.njit(cache=True)
def advance_wind(on, stream, x, Ad, Ld, C, frame, mean, wind_out):
    """One control period of every turbulent vehicle's Dryden state, and its wind in G:
    x <- Ad x + Ld e; wind = mean + frame (C x) (``frame`` (3, 3): columns u, v, w in G)."""
    e = np.empty(5)
    nx = np.empty(5)
    for v in range(x.shape[0]):
        if not on[v]:
            continue
        fill_normals(stream, v, e)
        for i in range(5):
            acc = 0.0
            for j in range(5):
                acc += Ad[v, i, j] * x[v, j] + Ld[v, i, j] * e[j]
            nx[i] = acc
        for i in range(5):
            x[v, i] = nx[i]
        for c in range(3):
            wind_out[v, c] = mean[v, c]
        for comp in range(3):
            t = 0.0
            for j in range(5):
                t += C[v, comp, j] * x[v, j]
            for c in range(3):
                wind_out[v, c] += frame[v, c, comp] * t


# ----------------------------------------------------------------------------- sensor noise


@numba.njit(cache=True)
def measured_state(s, std, bias, stream, v, out):
    """out (17,) = the state s as measured: position, velocity and body rates plus bias and white
    noise, the attitude rotated by the rotation vector bias + noise (in B: q (x) exp(phi / 2));
    std, bias (12,): position, velocity, attitude, body rates."""
    e = np.empty(12)
    fill_normals(stream, v, e)
    for k in range(s.shape[0]):
        out[k] = s[k]
    for c in range(3):
        out[c] = s[c] + bias[c] + std[c] * e[c]
        out[3 + c] = s[3 + c] + bias[3 + c] + std[3 + c] * e[3 + c]
        out[10 + c] = s[10 + c] + bias[9 + c] + std[9 + c] * e[9 + c]
    px = bias[6] + std[6] * e[6]
    py = bias[7] + std[7] * e[7]
    pz = bias[8] + std[8] * e[8]
    angle = math.sqrt(px * px + py * py + pz * pz)
    if angle > 0.0:
        sk = math.sin(0.5 * angle) / angle
        dw, dx, dy, dz = math.cos(0.5 * angle), px * sk, py * sk, pz * sk
        qw, qx, qy, qz = s[6], s[7], s[8], s[9]
        out[6] = qw * dw - qx * dx - qy * dy - qz * dz
        out[7] = qw * dx + qx * dw + qy * dz - qz * dy
        out[8] = qw * dy - qx * dz + qy * dw + qz * dx
        out[9] = qw * dz + qx * dy - qy * dx + qz * dw


# ----------------------------------------------------------------------------- per-episode draws


def wind_frame(mean: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
    """(3, 3) columns u, v, w in G: u along the mean's horizontal direction (drawn when the mean
    has none), v horizontal across it, w up."""
    n = math.hypot(float(mean[0]), float(mean[1]))
    if n > 1e-9:
        c, s = float(mean[0]) / n, float(mean[1]) / n
    else:
        a = 0.0 if rng is None else float(rng.uniform(0.0, 2.0 * math.pi))
        c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # u, v = z x u, w = z
