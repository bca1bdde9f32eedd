"""Gravity, in one place: the grasp formulation, the Drake scene and the physics check read it here.

GRAVITY_W: (3,) m/s^2 in the world frame W (z up), as the paper: 9.8 m/s^2 along -z. A tuple,
so no caller can change it for the others; take ``np.array(GRAVITY_W)`` for arithmetic.
"""

from __future__ import annotations

#: (x, y, z) m/s^2 in W: the paper's 9.8 m/s^2 along -z.
GRAVITY_W: tuple[float, float, float] = (0.0, 0.0, -9.8)
