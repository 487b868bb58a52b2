"""The attractive part of the field: Eqs. (8)-(11)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .rotations import orientation_error

__all__ = ["Attraction", "attraction"]


class Attraction(NamedTuple):
    force: np.ndarray  # F_att of Eq. (8) [N-like], shape (3,)
    moment: np.ndarray  # M_att of Eq. (9), shape (3,)
    torque: np.ndarray  # T_att of Eq. (11), shape (njoints,)
    position_error: float  # |P_f - P_c| [m]
    orientation_error: np.ndarray  # e_o of Eq. (10) (restoring sign), shape (3,)


def attraction(
    goal_pos, goal_quat, pos, quat, flange_jacobian, k_position: float, k_orientation: float
) -> Attraction:
    """Eqs. (8)-(11).

    Args:
        goal_pos, pos: goal and current flange positions [m], shape (3,).
        goal_quat, quat: goal and current flange orientations (w, x, y, z).
        flange_jacobian: rows [J_v; J_w] at the flange, shape (6, njoints).
        k_position, k_orientation: k_att,p and k_att,o.
    """
    dp = np.asarray(goal_pos) - pos
    f = k_position * dp  # Eq. (8)
    e_o = orientation_error(goal_quat, quat)  # Eq. (10), restoring sign (see rotations.py)
    m = k_orientation * e_o  # Eq. (9)
    # Eq. (11): T_att = J^T [M; F]; our Jacobian stacks [J_v; J_w], so the wrench is [F; M].
    torque = flange_jacobian.T @ np.concatenate([f, m])
    return Attraction(f, m, torque, float(np.linalg.norm(dp)), e_o)
