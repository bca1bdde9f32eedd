"""Small SIPCC problems with known solutions, for the solver-core tests and benchmark.

* :class:`ChebyshevProblem`: a classic SIP without forces (r = 0): the best uniform approximation
  of y^n on [-1, 1] by a polynomial of degree n-1; optimum error 2^(1-n), p*(y) = y^n - T_n(y)/2^(n-1).
* :class:`DiskInCradleProblem`: grasp-like (fixed object, moving "robot", linear aggregate): a fixed
  disk held under gravity by a translating V-shaped cradle with friction; two contacts, forces at
  the friction-cone limit in closed form.
* :class:`DiskInBowlProblem`: a translating disk resting in a fixed circular bowl; the contact
  normal is the bowl's, so the aggregate is nonlinear in x; one contact at the bottom carrying m*g.

2D throughout: positions in metres, forces in newtons, torques in N*m; signed distances are
positive apart and negative inside.
"""

from __future__ import annotations

import numpy as np

from sipcc_drake.sipcc import SipccProblem

GRAVITY = 9.8  # m/s^2, along -y


def _cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


class ChebyshevProblem(SipccProblem):
    """min t s.t. t - s * (y^n - p(y)) >= 0 for y in [-1, 1], s in {+1, -1}.

    x = (t, c_0, ..., c_{n-1}), p(y) = sum_j c_j y^j. Index rows [y, s]; two groups (s = +1, -1),
    each a grid of `samples` values of y. `t_max` bounds t above (below 2^(1-n): infeasible).
    """

    force_dim = 0
    normal_force_index = 0
    index_dim = 2
    num_aggregate = 0

    def __init__(
        self,
        degree: int = 3,
        samples: int = 2001,
        t_max: float = 10.0,
        fixed: tuple[int, float] | None = None,
    ) -> None:
        """fixed = (j, value): the extra constraint c_j = value (through add_extra_constraints)."""
        self.degree = degree
        self.fixed = fixed
        self.num_variables = degree + 1
        self.t_max = t_max
        self.grid = np.linspace(-1.0, 1.0, samples)
        self._grid_powers = self.grid[:, None] ** np.arange(degree)
        self._grid_target = self.grid**degree

    @property
    def optimum(self) -> float:
        return 2.0 ** (1 - self.degree)

    def optimal_coefficients(self) -> np.ndarray:
        """c of p*(y) = y^n - T_n(y) / 2^(n-1)."""
        T = np.polynomial.chebyshev.cheb2poly([0] * self.degree + [1])
        mono = np.zeros(self.degree + 1)
        mono[-1] = 1.0
        return (mono - T / 2 ** (self.degree - 1))[: self.degree]

    def variable_bounds(self):
        lb = np.full(self.num_variables, -10.0)
        ub = np.full(self.num_variables, 10.0)
        ub[0] = self.t_max
        return lb, ub

    def _residual(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        powers = y[:, None] ** np.arange(self.degree)
        return y**self.degree - powers @ x[1:], powers

    def constraint(self, x, Y):
        y, s = Y[:, 0], Y[:, 1]
        e, powers = self._residual(x, y)
        g = x[0] - s * e
        J = np.empty((len(Y), self.num_variables))
        J[:, 0] = 1.0
        J[:, 1:] = s[:, None] * powers
        return g, J

    def constraint_sparsity(self, Y):
        """t always; c_j only where y^j != 0 (at y = 0 only c_0)."""
        S = np.ones((len(Y), self.num_variables), dtype=bool)
        S[:, 2:] = (Y[:, 0] != 0.0)[:, None]
        return S

    def add_extra_constraints(self, prog, x_vars):
        if self.fixed is None:
            return []
        j, value = self.fixed
        return [prog.AddLinearEqualityConstraint(np.ones((1, 1)), np.array([value]), x_vars[1 + j : 2 + j])]

    def deepest_points(self, x):
        e = self._grid_target - self._grid_powers @ x[1:]
        rows, values = [], []
        for s in (1.0, -1.0):
            g = x[0] - s * e
            j = int(np.argmin(g))
            rows.append([self.grid[j], s])
            values.append(g[j])
        return np.array(rows), np.array(values)

    def index_distance(self, Y_a, Y_b):
        d = np.abs(Y_a[:, None, 0] - Y_b[None, :, 0])
        return np.where(Y_a[:, None, 1] == Y_b[None, :, 1], d, np.inf)

    def conic_matrix(self, Y):
        return np.zeros((len(Y), 0, 0))

    def aggregate(self, x, Y, Z):
        return np.zeros(0), np.zeros((0, self.num_variables)), np.zeros((0, 0))

    def objective(self, x, Y, Z):
        grad = np.zeros(self.num_variables)
        grad[0] = 1.0
        return float(x[0]), grad, np.zeros(0)


def _pyramid(mu: float, N: int) -> np.ndarray:
    """(N, 1, 3): mu * f_N - f_t+ - f_t- >= 0 for z = (f_N, f_t+, f_t-)."""
    return np.tile(np.array([[[mu, -1.0, -1.0]]]), (N, 1, 1))


class DiskInCradleProblem(SipccProblem):
    """A fixed disk (radius rho, centre at the origin, mass m) held by a translating V cradle.

    x = (a_x, a_y): the cradle's apex. The walls leave the apex at half-angle psi from the
    vertical; wall w has inward normal n_0 = (-cos psi, sin psi) (right), n_1 = (cos psi, sin psi)
    (left) and g(x, [p, w]) = n_w . (p - a), the distance of disk point p to wall w's line.
    Index rows [p_x, p_y, w] (groups: the two walls, like robot links). The force on the disk at
    p is f_N n_p + (f_t+ - f_t-) t_p, n_p = -p/|p| its inward normal, t_p the CCW tangent; balance
    is sum f + m*(0, -g) = 0 and sum p x f = 0 (torque about the centre): linear in Z.
    Objective ||Z||^2 (N^2) picks the least-norm forces.
    """

    force_dim = 3
    normal_force_index = 0
    index_dim = 3
    num_aggregate = 3
    aggregate_is_linear = True

    def __init__(
        self, radius: float = 0.05, half_angle: float = np.pi / 6, mass: float = 1.0, mu: float = 0.5,
        samples: int = 360,
    ) -> None:
        self.rho, self.psi, self.mass, self.mu = radius, half_angle, mass, mu
        self.num_variables = 2
        angles = 2 * np.pi * np.arange(samples) / samples
        self.points = radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        c, s = np.cos(half_angle), np.sin(half_angle)
        self.normals = np.array([[-c, s], [c, s]])

    # closed form -----------------------------------------------------------------------------
    def optimal_apex(self) -> np.ndarray:
        return np.array([0.0, -self.rho / np.sin(self.psi)])

    def contact_points(self) -> np.ndarray:
        """(2, 2): where the disk touches wall 0 and wall 1."""
        return -self.rho * self.normals

    def contact_forces(self) -> tuple[float, float]:
        """(f_N, |f_t|) at each contact: friction at the cone limit when cot(psi) > mu."""
        half = self.mass * GRAVITY / 2
        s, c = np.sin(self.psi), np.cos(self.psi)
        if c / s <= self.mu:
            return half * s, half * c
        fn = half / (s + self.mu * c)
        return fn, self.mu * fn

    # interface ------------------------------------------------------------------------------
    def variable_bounds(self):
        return np.full(2, -1.0), np.full(2, 1.0)

    def constraint(self, x, Y):
        n = self.normals[Y[:, 2].astype(int)]
        return np.einsum("ij,ij->i", n, Y[:, :2] - x), -n

    def deepest_points(self, x):
        g = (self.points - x) @ self.normals.T  # (M, 2)
        j = np.argmin(g, axis=0)
        Y = np.array([[*self.points[j[w]], w] for w in range(2)])
        return Y, g[j, [0, 1]]

    def index_distance(self, Y_a, Y_b):
        d = np.linalg.norm(Y_a[:, None, :2] - Y_b[None, :, :2], axis=2)
        return np.where(Y_a[:, None, 2] == Y_b[None, :, 2], d, np.inf)

    def conic_matrix(self, Y):
        return _pyramid(self.mu, len(Y))

    def _frames(self, Y):
        p = Y[:, :2]
        n = -p / np.linalg.norm(p, axis=1, keepdims=True)
        t = np.stack([n[:, 1], -n[:, 0]], axis=1)  # CCW tangent of the disk
        return p, n, t

    def aggregate_linear(self, Y):
        N = len(Y)
        p, n, t = self._frames(Y)
        B = np.zeros((3, 3 * N))
        B[:2, 0::3] = n.T
        B[:2, 1::3] = t.T
        B[:2, 2::3] = -t.T
        B[2, 0::3] = _cross2(p, n)
        B[2, 1::3] = _cross2(p, t)
        B[2, 2::3] = -_cross2(p, t)
        s0 = np.array([0.0, -self.mass * GRAVITY, 0.0])
        return s0, B

    def aggregate(self, x, Y, Z):
        s0, B = self.aggregate_linear(Y)
        return s0 + B @ Z.ravel(), np.zeros((3, 2)), B

    def objective(self, x, Y, Z):
        return float(np.sum(Z**2)), np.zeros(2), 2.0 * Z.ravel()


class DiskInBowlProblem(SipccProblem):
    """A translating disk (radius rho, mass m) in a fixed circular bowl (radius R, centre origin).

    x = c, the disk centre. Index rows u = disk-frame offsets of boundary samples (p = c + u);
    g(x, u) = R - |p| (one group). The force at p is f_N n + (f_t+ - f_t-) t with n = -p/|p| the
    bowl's inward normal (depends on x: nonlinear aggregate), t = n rotated by +90 degrees;
    balance: sum f + m*(0, -g) = 0 and sum u x f = 0 (torque about the centre).
    Objective weight * ||Z||^2. Equilibrium: c = (0, -(R - rho)), one contact at u = (0, -rho)
    carrying (0, m*g), no friction.
    """

    force_dim = 3
    normal_force_index = 0
    index_dim = 2
    num_aggregate = 3

    def __init__(
        self, radius: float = 0.05, bowl_radius: float = 0.1, mass: float = 1.0, mu: float = 0.5,
        samples: int = 360, weight: float = 1e-2,
    ) -> None:
        self.rho, self.R, self.mass, self.mu, self.weight = radius, bowl_radius, mass, mu, weight
        self.num_variables = 2
        angles = 2 * np.pi * np.arange(samples) / samples - np.pi / 2
        self.offsets = radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)

    def optimal_centre(self) -> np.ndarray:
        return np.array([0.0, -(self.R - self.rho)])

    def centre_at_angle(self, angle: float, gap: float = 0.0) -> np.ndarray:
        """Disk centre touching the bowl at `angle` from the bottom (rad), lifted by `gap` (m)."""
        d = self.R - self.rho - gap
        return d * np.array([np.sin(angle), -np.cos(angle)])

    def variable_bounds(self):
        return np.full(2, -0.2), np.full(2, 0.2)

    def constraint(self, x, Y):
        p = x + Y
        norm = np.linalg.norm(p, axis=1)
        return self.R - norm, -p / norm[:, None]

    def deepest_points(self, x):
        g = self.R - np.linalg.norm(x + self.offsets, axis=1)
        j = int(np.argmin(g))
        return self.offsets[j : j + 1].copy(), g[j : j + 1]

    def conic_matrix(self, Y):
        return _pyramid(self.mu, len(Y))

    def aggregate(self, x, Y, Z):
        N = len(Y)
        p = x + Y
        norm = np.linalg.norm(p, axis=1)
        q = p / norm[:, None]
        n = -q
        t = np.stack([-n[:, 1], n[:, 0]], axis=1)
        fn, ft = Z[:, 0], Z[:, 1] - Z[:, 2]
        f = fn[:, None] * n + ft[:, None] * t
        s = np.concatenate([f.sum(axis=0) + np.array([0.0, -self.mass * GRAVITY]), [_cross2(Y, f).sum()]])
        # dn/dc = -(I - q q^T)/|p|; dt/dc = J90 dn/dc with J90 = [[0, -1], [1, 0]].
        P = (np.eye(2)[None] - q[:, :, None] * q[:, None, :]) / norm[:, None, None]
        dn = -P
        J90 = np.array([[0.0, -1.0], [1.0, 0.0]])
        dt = np.einsum("ab,ibc->iac", J90, dn)
        df = fn[:, None, None] * dn + ft[:, None, None] * dt  # (N, 2, 2)
        ds_dx = np.zeros((3, 2))
        ds_dx[:2] = df.sum(axis=0)
        ds_dx[2] = (Y[:, 0, None] * df[:, 1, :] - Y[:, 1, None] * df[:, 0, :]).sum(axis=0)
        ds_dZ = np.zeros((3, 3 * N))
        ds_dZ[:2, 0::3] = n.T
        ds_dZ[:2, 1::3] = t.T
        ds_dZ[:2, 2::3] = -t.T
        ds_dZ[2, 0::3] = _cross2(Y, n)
        ds_dZ[2, 1::3] = _cross2(Y, t)
        ds_dZ[2, 2::3] = -_cross2(Y, t)
        return s, ds_dx, ds_dZ

    def objective(self, x, Y, Z):
        return float(self.weight * np.sum(Z**2)), np.zeros(2), 2.0 * self.weight * Z.ravel()
