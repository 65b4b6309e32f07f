"""The paper's face rule (Section 3.3, eqs. 4 and 16-17): which obstacle face constrains the plan."""

from __future__ import annotations

import numba
import numpy as np

from .status import FaceReason


def select_face(r: np.ndarray, w: np.ndarray, normals: np.ndarray, offsets: np.ndarray,
                distance: float, beta: float, face_rule: str = "max_margin",
                no_face_rule: str = "vehicle_face") -> tuple[int, FaceReason]:
    """Section 3.3: the face whose exterior half-space constrains the predicted outputs.

    Args: vehicle position r (3,), current waypoint w (3,), unit-normal faces (n_s, 3), (n_s,),
    distance d*_k from r to the obstacle (m), perception radius beta (m).
    Returns (face index or -1, reason).

    * ``d*_k > beta``: no face.
    * Qualifying faces: Theta_i r >= theta_i and Theta_i w >= theta_i (r, w in I_i).
      ``max_margin`` (default) picks the one maximizing min(Theta_i r - theta_i, Theta_i w - theta_i):
      the plane separating both points from the obstacle with the most room, i.e. the constraint
      that cuts off the least around the vehicle and its goal. ``nearest`` picks the face whose
      plane is farthest from r among qualifying ones, i.e. the face the nearest point lies on.
    * None qualifies (the waypoint is behind the obstacle as seen from the vehicle):
      ``vehicle_face`` (default) keeps the vehicle out with the face of largest Theta_i r - theta_i
      (safety first; the vehicle may then stall at the face), ``ignore`` drops the obstacle.
    * The vehicle inside the obstacle (no face holds it): no face; the constraint could not hold.
    """
    face, code = select_face_kernel(np.asarray(r, dtype=float), np.asarray(w, dtype=float),
                              np.ascontiguousarray(normals, dtype=float),
                              np.ascontiguousarray(offsets, dtype=float), float(distance),
                              float(beta), face_rule == "max_margin", no_face_rule == "vehicle_face")
    return face, FACE_CODES[code]


FACE_CODES = (FaceReason.BEYOND_BETA, FaceReason.QUALIFIED, FaceReason.INSIDE, FaceReason.NO_FACE)


@numba.njit(cache=True)
def select_face_kernel(r, w, normals, offsets, distance, beta, max_margin, vehicle_face):
    """select_face, compiled: (face or -1, index into FACE_CODES); ties go to the first face."""
    if distance > beta:
        return -1, 0
    best, best_score = -1, -np.inf
    any_r, best_r, best_r_val = False, -1, -np.inf
    for i in range(normals.shape[0]):
        sr = normals[i, 0] * r[0] + normals[i, 1] * r[1] + normals[i, 2] * r[2] - offsets[i]
        sw = normals[i, 0] * w[0] + normals[i, 1] * w[1] + normals[i, 2] * w[2] - offsets[i]
        if sr >= 0:
            any_r = True
        if sr > best_r_val:
            best_r, best_r_val = i, sr
        if sr >= 0 and sw >= 0:
            score = min(sr, sw) if max_margin else sr
            if score > best_score:
                best, best_score = i, score
    if best >= 0:
        return best, 1
    if not any_r:
        return -1, 2
    if vehicle_face:
        return best_r, 3
    return -1, 3
