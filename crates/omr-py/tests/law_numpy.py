"""control-law.md written again in NumPy, independently of the Rust code: the reference
the tests compare `omr.Controller.step` against (dormancy, PD assist and saturation off),
and the NumPy side of the step benchmark."""

import numpy as np


def rot(phi):
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class NumpyLaw:
    """One controller's state (centers C (K, 12), widths (K,), weights W (K, 3)) and the
    13 steps of control-law.md."""

    def __init__(self, centers, widths, weights, *, kd, lam, gamma, zeta, eps_n, d_b,
                 boundary_layer, w_max, input_scale=None, prior=None):
        self.C = np.array(centers, dtype=np.float64)
        self.sigma = np.array(widths, dtype=np.float64)
        self.W = np.array(weights, dtype=np.float64)
        self.W_prior = np.zeros_like(self.W) if prior is None else np.array(prior, dtype=np.float64)
        self.kd = np.asarray(kd, dtype=np.float64)
        self.lam = np.asarray(lam, dtype=np.float64)
        self.gamma = np.asarray(gamma, dtype=np.float64)
        self.zeta, self.eps_n, self.d_b = float(zeta), float(eps_n), float(d_b)
        self.delta, self.w_max = float(boundary_layer), float(w_max)
        self.scale = np.ones(12) if input_scale is None else np.asarray(input_scale, dtype=np.float64)

    def step(self, q, v, q_d, dq_d, ddq_d, dt):
        q, v, q_d, dq_d, ddq_d = (np.asarray(a, dtype=np.float64) for a in (q, v, q_d, dq_d, ddq_d))
        J = rot(q[2])
        w = v[2]
        s_, c_ = np.sin(q[2]), np.cos(q[2])
        dJ = w * np.array([[-s_, -c_, 0.0], [c_, -s_, 0.0], [0.0, 0.0, 0.0]])
        e = q_d - q                                             # 1
        e[2] = np.arctan2(np.sin(e[2]), np.cos(e[2]))
        de = dq_d - J @ v                                       # 2
        s = de + self.lam * e                                   # 3
        dq_r = dq_d + self.lam * e                              # 4
        ddq_r = ddq_d + self.lam * de
        v_r = J.T @ dq_r                                        # 5
        dv_r = J.T @ (ddq_r - dJ @ v_r)
        x = np.concatenate([dv_r, v_r, v, q]) * self.scale      # 6
        d2 = np.sum((x[None, :] - self.C) ** 2, axis=1)
        phi = np.exp(-d2 / (2.0 * self.sigma**2))               # 7
        f_hat = self.W.T @ phi                                  # 8
        s_b = J.T @ s                                           # 9
        n_sb = np.linalg.norm(s_b)                              # 10
        alpha = np.zeros(3) if n_sb == 0 else (self.eps_n + self.d_b) * s_b / max(n_sb, self.delta)
        tau = f_hat + J.T @ (self.kd * s) + alpha               # 11
        self.W = self.W + dt * (np.outer(phi, s_b) - self.zeta * np.linalg.norm(s) * (self.W - self.W_prior)) * self.gamma  # 12
        n_w = np.linalg.norm(self.W)                            # 13
        if n_w > self.w_max:
            self.W *= self.w_max / n_w
        return tau, {"e": e, "s": s, "phi": phi, "f_hat": f_hat, "robust": alpha, "s_b": s_b}
