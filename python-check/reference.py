"""Independent reference: the paper's equations written again in NumPy and solved with SciPy's
DOP853 at tight tolerances. Shares no code with the FMU.

Conventions (docs/model.md): u = x_sensor - x_host, the springs push the sensor with
-f(u) and the host with +f(u); actuator g = alpha*(x_body - x_sensor) + f_ext, +g on the wheel
(or base), -g on the body.
"""

import numpy as np
from scipy.integrate import solve_ivp

PAPER_QC = dict(m1=100.0, m2=1000.0, K1=101.1e3, C1=20.0, K2=42.7e3, C2=1095.0)
PAPER_PLATFORM = dict(M1=15.0, k_lin=5000.0, k_cubic=1e5, c1=2.0)


def spring_force(u, k2=300.0, k3=100.0, l0=0.5, lam0=0.3, law=1):
    a = l0 - lam0
    if law == 1:
        s = np.sqrt(a * a + u * u)
        return k2 * u - 2.0 * k3 * u * (l0 - s) / s
    beta = k2 + 2 * k3 - 2 * k3 * l0 / a
    gamma = k3 * l0 / a**3
    return beta * u + gamma * u**3


def road(kind, t, p):
    """z(t), zdot(t) for a harmonic ('z0','omega') or multi-sine ('terms': [(A, w, phi)]) road."""
    terms = [(p["z0"], p["omega"], 0.0)] if kind == "harmonic" else p["terms"]
    z = sum(A * np.cos(w * t + ph) for A, w, ph in terms)
    zd = sum(-A * w * np.sin(w * t + ph) for A, w, ph in terms)
    return z, zd


def quarter_car_rhs(sensor, alpha, road_kind, road_p, qc=PAPER_QC):
    ms, c_rel, c_abs = sensor["m"], sensor["c_rel"], sensor["c_abs"]
    spring = {k: sensor[k] for k in ("k2", "k3", "l0", "lam0", "law")}

    def rhs(t, y):
        x1, v1, x2, v2, x3, v3 = y
        z, zd = road(road_kind, t, road_p)
        u, ud = x3 - x2, v3 - v2
        f = spring_force(u, **spring)
        g = alpha * (x2 - x3)
        a1 = (-qc["K1"] * (x1 - z) - qc["C1"] * (v1 - zd) - qc["K2"] * (x1 - x2) - qc["C2"] * (v1 - v2) + g) / qc["m1"]
        a2 = (-qc["K2"] * (x2 - x1) - qc["C2"] * (v2 - v1) + f + c_rel * ud - g) / qc["m2"]
        a3 = (-f - c_rel * ud - c_abs * v3) / ms
        return [v1, a1, v2, a2, v3, a3]

    return rhs


def platform_rhs(sensor, alpha, road_kind, road_p, pl=PAPER_PLATFORM):
    ms, c_rel, c_abs = sensor["m"], sensor["c_rel"], sensor["c_abs"]
    spring = {k: sensor[k] for k in ("k2", "k3", "l0", "lam0", "law")}

    def rhs(t, y):
        x1, v1, x2, v2 = y
        z, zd = road(road_kind, t, road_p)
        u, ud = x2 - x1, v2 - v1
        f = spring_force(u, **spring)
        g = alpha * (x1 - x2)
        r = x1 - z
        a1 = (-pl["k_lin"] * r - pl["k_cubic"] * r**3 - pl["c1"] * (v1 - zd) + f + c_rel * ud - g) / pl["M1"]
        a2 = (-f - c_rel * ud - c_abs * v2) / ms
        return [v1, a1, v2, a2]

    return rhs


def solve(rhs, n_states, t_eval):
    sol = solve_ivp(rhs, (0.0, t_eval[-1]), np.zeros(n_states), method="DOP853", t_eval=t_eval, rtol=1e-12, atol=1e-15)
    assert sol.success, sol.message
    return sol.y
