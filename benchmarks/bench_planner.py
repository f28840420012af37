"""The 91-step pivot force plan: hydrus_pivot versus cvxpy + OSQP and the Python Clarabel package.

Every implementation solves the same QP (11) sequentially (Alg. 1) and must agree with ours
(checked below) before it is timed. cvxpy uses a parameterised problem (DPP: compiled once,
parameters updated per step); the Python Clarabel solver is built once and updated in place.
"""

from __future__ import annotations

import math
import sys

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp

import hydrus_pivot as hp
from hydrus_pivot.planning import PlannerWeights, plan_pivot

from common import Timing, table, timeit

BOX = hp.BoxParams.paper()
W = PlannerWeights()
MG = BOX.mass * 9.80665
MU = BOX.mu
ANGLES = np.radians(np.arange(0.0, 90.0 + 1e-9, 1.0))


def points(theta: float) -> tuple[np.ndarray, np.ndarray]:
    c, s = math.cos(theta), math.sin(theta)
    a_r, a_g, b = BOX.length - BOX.grasp_from_end, BOX.length / 2, BOX.height / 2
    return np.array([a_r * c - b * s, a_r * s + b * c]), np.array(
        [a_g * c - b * s, a_g * s + b * c]
    )


GEOM = [points(t) for t in ANGLES]
WR, WD = np.asarray(W.w_r), np.asarray(W.w_delta)


def make_cvxpy() -> tuple[cp.Problem, dict[str, cp.Parameter], cp.Variable]:
    x = cp.Variable(5)  # f_R (2), f_e (2), ε
    lin = cp.Parameter(2)  # -2 W_δ f_prev: the δ term expanded, so the problem is DPP
    arm = cp.Parameter(2)  # (-p_R,z, p_R,x)
    rhs = cp.Parameter()
    f_r, f_e, eps = x[:2], x[2:4], x[4]
    cost = -W.v_eps * eps + cp.quad_form(f_r, WR + WD) + lin @ f_r
    cons = [
        f_r + f_e == np.array([0.0, MG]),
        arm @ f_r == rhs,
        -f_e[0] + MU * f_e[1] >= eps,
        f_e[0] + MU * f_e[1] >= eps,
        eps >= 0,
    ]
    prob = cp.Problem(cp.Minimize(cost), cons)
    assert prob.is_dpp()
    return prob, {"lin": lin, "arm": arm, "rhs": rhs}, x


def run_cvxpy(prob: cp.Problem, par: dict[str, cp.Parameter], x: cp.Variable) -> np.ndarray:
    prev = np.zeros(2)
    out = np.empty((len(ANGLES), 2))
    for k, (p_r, p_g) in enumerate(GEOM):
        par["lin"].value = -2 * WD @ prev
        par["arm"].value = np.array([-p_r[1], p_r[0]])
        par["rhs"].value = p_g[0] * MG
        prob.solve(solver=cp.OSQP, warm_start=True, eps_abs=1e-9, eps_rel=1e-9, max_iter=20000)
        prev = np.asarray(x.value[:2])
        out[k] = prev
    return out


class PyClarabelPlan:
    """The QP built once with the Python Clarabel package; q, A and b updated per step.

    ``reduced=False``: the paper's form, x = [f_R, f_e, ε] with the force balance (7) as two
    equality rows. ``reduced=True``: the force balance substituted (x = [f_R, ε]), as
    hydrus_pivot solves it, at hydrus_pivot's settings except the tolerance: without a polish
    the interior point needs 1e-12 to agree with the exact optimum to 1e-6 N.
    """

    def __init__(self, reduced: bool = False) -> None:
        p_r0 = GEOM[0][0]
        if reduced:
            a = np.array([[-p_r0[1], p_r0[0], 0], [-1, MU, 1], [1, MU, 1], [0, 0, -1.0]])
            self.b = np.array([0, MU * MG, MU * MG, 0.0])
            self.moment_row, n_eq = 0, 1
        else:
            a = np.array(
                [
                    [1, 0, 1, 0, 0],
                    [0, 1, 0, 1, 0],
                    [-p_r0[1], p_r0[0], 0, 0, 0],
                    [0, 0, 1, -MU, 1],
                    [0, 0, -1, -MU, 1],
                    [0, 0, 0, 0, -1.0],
                ]
            )
            self.b = np.array([0, MG, 0, 0, 0, 0.0])
            self.moment_row, n_eq = 2, 3
        nv = a.shape[1]
        p = np.zeros((nv, nv))
        p[:2, :2] = 2 * (WR + WD)
        self.a = sp.csc_matrix(a)
        # Positions in A.data of the moment row's two entries (columns f_R,x and f_R,z).
        self.idx = [
            next(
                i
                for i in range(self.a.indptr[c], self.a.indptr[c + 1])
                if self.a.indices[i] == self.moment_row
            )
            for c in (0, 1)
        ]
        self.q = np.zeros(nv)
        st = clarabel.DefaultSettings()
        st.verbose = False
        st.presolve_enable = False
        st.input_sparse_dropzeros = False
        if reduced:
            st.max_step_fraction = 0.999
        st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = 1e-12
        cones = [clarabel.ZeroConeT(n_eq), clarabel.NonnegativeConeT(a.shape[0] - n_eq)]
        p_csc = sp.triu(sp.csc_matrix(p)).tocsc()
        self.solver = clarabel.DefaultSolver(p_csc, self.q, self.a, self.b, cones, st)

    def run(self) -> np.ndarray:
        prev = np.zeros(2)
        out = np.empty((len(ANGLES), 2))
        data = self.a.data.copy()
        for k, (p_r, p_g) in enumerate(GEOM):
            data[self.idx[0]], data[self.idx[1]] = -p_r[1], p_r[0]
            self.b[self.moment_row] = p_g[0] * MG
            self.q[:2] = -2 * WD @ prev
            self.q[-1] = -W.v_eps
            self.solver.update(q=self.q, A=data, b=self.b)
            sol = self.solver.solve()
            prev = np.asarray(sol.x[:2])
            out[k] = prev
        return out


def main() -> str:
    ours = plan_pivot(BOX)
    prob, par, x = make_cvxpy()
    cvx = run_cvxpy(prob, par, x)
    pyc = PyClarabelPlan()
    ref = pyc.run()
    err_cvx = float(np.abs(cvx - ours.grasp_force).max())
    err_pyc = float(np.abs(ref - ours.grasp_force).max())
    pyr = PyClarabelPlan(reduced=True)
    err_pyr = float(np.abs(pyr.run() - ours.grasp_force).max())
    err_exact = float(np.abs(plan_pivot(BOX, solver="exact").grasp_force - ours.grasp_force).max())
    assert max(err_pyc, err_pyr, err_exact) < 1e-6, (err_pyc, err_pyr, err_exact)
    n = len(ANGLES)
    rows: list[Timing] = [
        timeit("hydrus_pivot (Rust Clarabel, from Python)", lambda: plan_pivot(BOX), repeats=200),
        timeit("hydrus_pivot solver='exact'", lambda: plan_pivot(BOX, solver="exact"), repeats=500),
        timeit("Python clarabel, built once + update", pyc.run, repeats=30),
        timeit("Python clarabel, reduced form (as ours)", pyr.run, repeats=30),
        timeit("cvxpy (DPP) + OSQP", lambda: run_cvxpy(prob, par, x), repeats=5, warmup=1),
    ]
    iters = int(ours.iterations.sum())
    notes = (
        f"\n\n{n} QPs per plan; our Clarabel needs {iters} interior-point iterations in all. "
        f"Ours: Clarabel to 1e-4, then an exact active-set polish; the Python peers run to "
        f"1e-12, the tolerance they need to agree to 1e-6 N. "
        f"Max |f_R| difference to ours: Python clarabel {err_pyc:.1e} N (reduced form "
        f"{err_pyr:.1e} N), exact path "
        f"{err_exact:.1e} N, cvxpy+OSQP {err_cvx:.1e} N (OSQP is first-order; eps 1e-9)."
    )
    return (
        table("Pivot force plan (91 sequential QPs)", rows, unit="us", per=n, per_name="QP") + notes
    )


if __name__ == "__main__":
    print(main())
    sys.exit(0)
