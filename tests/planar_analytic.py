"""A hand-derived model of planar point-mass arms, independent of Pinocchio and of
``tools/generate_models.py``: the parameters are typed in from the paper's tables.

Link i (length l_i) ends in a point mass m_i; phi_k = q_1 + ... + q_k is the absolute
angle of link k above the horizontal; gravity g acts along -y of the arm's plane.
Mass i sits at p_i = sum_{k<=i} l_k (cos phi_k, sin phi_k), so

    M_ab = sum_i m_i sum_{k,l in [max(a,b)..i]} ... (general form below),
    G_a  = sum_{i>=a} m_i g sum_{k=a..i} l_k cos phi_k,

plus the shipped models' tiny rotational inertia I0 per mass (about the joint axes,
which are all parallel), contributing I0 * #{i >= max(a, b)} to M_ab.
"""

from __future__ import annotations

import numpy as np

G_ACC = 9.81
#: The shipped URDFs give each point mass this rotational inertia [kg m^2].
POINT_INERTIA = 1e-9

#: Paper Table 1.
PLANAR2 = {"lengths": [0.2, 0.18], "masses": [0.5, 0.2]}
#: Paper Table 4.
PLANAR6 = {"lengths": [0.5, 0.6, 0.5, 0.4, 0.6, 0.5], "masses": [2.0, 1.0, 1.0, 0.5, 0.5, 0.5]}


class PlanarArm:
    def __init__(self, lengths, masses, inertia=POINT_INERTIA, g=G_ACC):
        self.l = np.asarray(lengths, float)
        self.m = np.asarray(masses, float)
        self.n = len(self.l)
        self.inertia = inertia
        self.g = g

    def _phi(self, q):
        return np.cumsum(q)

    def mass_matrix(self, q):
        n, l, m = self.n, self.l, self.m
        phi = self._phi(q)
        M = np.zeros((n, n))
        for i in range(n):  # mass i
            # d p_i / d q_a = sum_{k=a..i} l_k (-sin phi_k, cos phi_k)
            J = np.zeros((2, n))
            for a in range(i + 1):
                J[0, a] = -np.sum(l[a : i + 1] * np.sin(phi[a : i + 1]))
                J[1, a] = np.sum(l[a : i + 1] * np.cos(phi[a : i + 1]))
            M += m[i] * J.T @ J
        for a in range(n):
            for b in range(n):
                M[a, b] += self.inertia * (n - max(a, b))
        return M

    def mass_matrix_derivative(self, q):
        """dM[a, b] / dq_c as an array [c, a, b], from M_ab = sum_i m_i sum_{k>=a, l>=b}^{i} l_k l_l cos(phi_k - phi_l)."""
        n, l, m = self.n, self.l, self.m
        phi = self._phi(q)
        dM = np.zeros((n, n, n))
        for i in range(n):
            for a in range(i + 1):
                for b in range(i + 1):
                    for k in range(a, i + 1):
                        for kk in range(b, i + 1):
                            s = -l[k] * l[kk] * np.sin(phi[k] - phi[kk]) * m[i]
                            for c in range(n):
                                dphi = (1.0 if c <= k else 0.0) - (1.0 if c <= kk else 0.0)
                                dM[c, a, b] += s * dphi
        return dM

    def christoffel(self, q):
        """c[i, j, k] = 1/2 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) (paper Section II)."""
        d = self.mass_matrix_derivative(q)  # d[c, a, b] = dM_ab/dq_c
        return 0.5 * (np.einsum("ikj->ijk", d) + np.einsum("jki->ijk", d) - np.einsum("kij->ijk", d))

    def coriolis_matrix(self, q, qd):
        """C[k, j] = sum_i c_ijk qd_i."""
        return np.einsum("ijk,i->kj", self.christoffel(q), qd)

    def gravity(self, q):
        n, l, m, g = self.n, self.l, self.m, self.g
        phi = self._phi(q)
        G = np.zeros(n)
        for a in range(n):
            for i in range(a, n):
                G[a] += m[i] * g * np.sum(l[a : i + 1] * np.cos(phi[a : i + 1]))
        return G

    def gravity_jacobian(self, q):
        n, l, m, g = self.n, self.l, self.m, self.g
        phi = self._phi(q)
        dG = np.zeros((n, n))
        for a in range(n):
            for c in range(n):
                for i in range(a, n):
                    ks = range(max(a, c), i + 1)
                    dG[a, c] -= m[i] * g * sum(l[k] * np.sin(phi[k]) for k in ks)
        return dG

    def eq46_k_gi(self):
        """Paper eq. (46): k_gi = n g sum_{j>=i} (sum_{k>=j} m_k) l_j."""
        n, l, m, g = self.n, self.l, self.m, self.g
        return np.array([n * g * sum(m[j:].sum() * l[j] for j in range(i, n)) for i in range(n)])


def planar2_eq42(q, qd, inertia=POINT_INERTIA):
    """Paper eqs. (42)-(43) with ERRATA's corrections (m2 in M11, C21 = h qd1), plus I0."""
    l1, l2 = PLANAR2["lengths"]
    m1, m2 = PLANAR2["masses"]
    g = G_ACC
    c1, c2, s2 = np.cos(q[0]), np.cos(q[1]), np.sin(q[1])
    c12 = np.cos(q[0] + q[1])
    M = np.array(
        [
            [
                (m1 + m2) * l1**2 + 2 * m2 * l1 * l2 * c2 + m2 * l2**2 + 2 * inertia,
                m2 * l1 * l2 * c2 + m2 * l2**2 + inertia,
            ],
            [m2 * l1 * l2 * c2 + m2 * l2**2 + inertia, m2 * l2**2 + inertia],
        ]
    )
    h = m2 * l1 * l2 * s2
    C = np.array([[-h * qd[1], -h * (qd[0] + qd[1])], [h * qd[0], 0.0]])
    G = np.array([(m1 + m2) * g * l1 * c1 + m2 * g * l2 * c12, m2 * g * l2 * c12])
    return M, C, G
