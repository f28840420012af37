"""The free-grid evaluator on 10⁶ configurations versus numpy, and the default grasp optimizer.

Both sides compute the same thing for every joint vector of a random batch (within and beyond
the joint limits): the quad's kinematics and CoG, the allocation Q in the CoG frame, hover
thrust (3), its variance, feasibility (joint limits, self-collision, singular Q by the singular
values, thrust limits; the same order as the model) and the closed-form control authority. The
numpy version is vectorised over the batch (batched ``np.linalg.svd``/``inv``); it must agree
with ours (checked below) before anything is timed.
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np

import hydrus_pivot as hp

from common import Timing, table, timeit

M = 1_000_000
G = 9.80665


class NumpyGrid:
    """The model's hover quantities for a batch of joint vectors, in numpy."""

    def __init__(self, robot: hp.RobotParams) -> None:
        # The lumped bodies (end effectors merged in) come from the model: the set-up is not
        # timed; the per-configuration maths of __call__ is the peer.
        bodies = hp.RobotModel(robot).link_bodies()
        self.n = len(bodies)
        self.m = np.array([b["mass"] for b in bodies], dtype=float)
        self.com = np.array([b["com"] for b in bodies], dtype=float)[:, :2]
        self.mass = self.m.sum()
        d = self.d = robot.to_dict()
        self.l = d["link_length"]
        ee = d["end_effector"]
        a, al = ee["arm_length"], ee["arm_angle"]
        self.head = np.array([-a * math.cos(al), a * math.sin(al)])
        self.tail = np.array([self.l + a * math.cos(al), a * math.sin(al)])
        links = d["links"]
        self.rotor = np.array([lk["rotor"] for lk in links], dtype=float)[:, :2]
        self.drag = np.array([lk["rotor_direction"] for lk in links]) * d["m_f_rate"]
        self.base = d["baselink"] - 1
        self.guard = d["rotor_guard_radius"]
        self.r = ee["sphere_radius"]

    def __call__(self, q: np.ndarray, joint_torque: bool = True) -> dict[str, np.ndarray]:
        d, n = self.d, self.n
        yaw = np.zeros((len(q), n))
        yaw[:, 1:] = np.cumsum(q, axis=1)
        c, s = np.cos(yaw), np.sin(yaw)
        o = np.zeros((len(q), n, 2))
        o[:, 1:, 0] = np.cumsum(c[:, :-1], axis=1) * self.l
        o[:, 1:, 1] = np.cumsum(s[:, :-1], axis=1) * self.l

        def point(p: np.ndarray) -> np.ndarray:  # p (n, 2) in the link frames
            x = o[..., 0] + c * p[:, 0] - s * p[:, 1]
            y = o[..., 1] + s * p[:, 0] + c * p[:, 1]
            return np.stack([x, y], -1)

        cog = np.einsum("kid,i->kd", point(self.com), self.m) / self.mass
        rotor = point(self.rotor)
        cb, sb = c[:, self.base, None], s[:, self.base, None]
        dx, dy = rotor[..., 0] - cog[:, None, 0], rotor[..., 1] - cog[:, None, 1]
        px, py = cb * dx + sb * dy, -sb * dx + cb * dy
        q_mat = np.empty((len(q), 4, n))
        q_mat[:, 0], q_mat[:, 1], q_mat[:, 2], q_mat[:, 3] = py, -px, self.drag, 1.0
        sv = np.linalg.svd(q_mat, compute_uv=False)
        singular = sv[:, -1] < 1e-7 * sv[:, 0]
        safe = np.where(singular[:, None, None], np.eye(4), q_mat)
        inv = np.linalg.inv(safe)
        if singular.any():
            inv[singular] = np.linalg.pinv(q_mat[singular], rcond=1e-7)
        thrust = inv[:, :, 3] * (self.mass * G)
        tol = 3.8e-4
        joint = np.any((q < d["joint_min"] - tol) | (q > d["joint_max"] + tol), axis=1)
        collide = np.zeros(len(q), dtype=bool)
        for i in range(n):
            for j in range(i + 2, n):
                collide |= np.linalg.norm(rotor[:, i] - rotor[:, j], axis=-1) < 2 * self.guard
        head = self.head
        tail = o[:, -1] + np.stack(
            [
                c[:, -1] * self.tail[0] - s[:, -1] * self.tail[1],
                s[:, -1] * self.tail[0] + c[:, -1] * self.tail[1],
            ],
            -1,
        )
        near = self.guard + self.r
        for i in range(1, n):
            collide |= np.linalg.norm(head - rotor[:, i], axis=-1) < near
        for i in range(n - 1):
            collide |= np.linalg.norm(tail - rotor[:, i], axis=-1) < near
        collide |= np.linalg.norm(head - tail, axis=-1) < 2 * self.r
        out_t = np.any((thrust < d["thrust_min"]) | (thrust > d["thrust_max"]), axis=1)
        reason = np.select([joint, collide, singular, out_t], [1, 2, 3, 4], 0).astype(np.uint8)
        margin = np.maximum(np.minimum(d["thrust_max"] - thrust, thrust - d["thrust_min"]), 0)
        dk = np.abs(inv[:, :, :3])
        with np.errstate(divide="ignore"):
            ratio = np.where(dk > 1e-15, margin[:, :, None] / dk, np.inf)
        authority = np.where((reason == 0)[:, None], ratio.min(axis=1), 0.0)
        out = {
            "hover_thrust": thrust,
            "thrust_variance": thrust.var(axis=1),
            "authority": authority,
            "reason_code": reason,
        }
        if joint_torque:
            distal = np.cumsum((self.drag * thrust)[:, ::-1], axis=1)[:, ::-1]
            out["joint_torque"] = -distal[:, 1:]
        return out


def main() -> str:
    robot = hp.RobotParams.hydrus()
    model = hp.RobotModel(robot)
    rng = np.random.default_rng(1)
    q = rng.uniform(-1.7, 1.7, size=(M, 3))
    ref = NumpyGrid(robot)
    ours = model.evaluate_grid(q)
    theirs = ref(q)
    same = ours["reason_code"] == theirs["reason_code"]
    ok = ~(theirs["reason_code"] == 3)
    # Relative error: rows near a singular Q have thrusts of 10³-10⁵ N (conditioning ~10⁷).
    err = {
        k: float((np.abs(ours[k][ok] - theirs[k][ok]) / (1 + np.abs(theirs[k][ok]))).max())
        for k in ("hover_thrust", "thrust_variance", "authority", "joint_torque")
    }
    assert same.mean() > 1 - 1e-5, f"reasons differ in {int((~same).sum())} rows"
    assert max(err.values()) < 1e-6, err
    reused = model.evaluate_grid(q)
    lean = model.evaluate_grid(q, joint_torque=False)
    rows: list[Timing] = [
        timeit("hydrus_pivot RobotModel.evaluate_grid (Rust)", lambda: model.evaluate_grid(q)),
        timeit(
            "hydrus_pivot evaluate_grid(q, out=previous) (arrays reused)",
            lambda: model.evaluate_grid(q, out=reused),
        ),
        timeit("numpy, vectorised over the batch", lambda: ref(q), repeats=3, warmup=1),
    ]
    # The benchmark quantities only: hover thrust, variance, authority, feasibility.
    lean_rows: list[Timing] = [
        timeit(
            "hydrus_pivot evaluate_grid(q, joint_torque=False)",
            lambda: model.evaluate_grid(q, joint_torque=False),
        ),
        timeit(
            "hydrus_pivot evaluate_grid(q, out=previous, joint_torque=False)",
            lambda: model.evaluate_grid(q, out=lean, joint_torque=False),
        ),
        timeit(
            "numpy, the same four quantities",
            lambda: ref(q, joint_torque=False),
            repeats=3,
            warmup=1,
        ),
    ]
    feasible = float(np.mean(ours["feasible"]))
    grid = table(
        f"Free-grid evaluation of {M:,} quad configurations",
        rows,
        unit="ns",
        per=M,
        per_name="configuration",
    )
    grid_lean = table(
        f"Hover thrust, variance, authority and feasibility only ({M:,} configurations)",
        lean_rows,
        unit="ns",
        per=M,
        per_name="configuration",
    )
    ratio = rows[2].median_s / rows[0].median_s
    notes = (
        f"\n\nOurs: {rows[0].median_s * 1e3:.1f} ms per 10⁶ configurations on "
        f"{os.cpu_count()} cores (rayon) with fresh output arrays (of which "
        f"{1 - rows[1].median_s / rows[0].median_s:.0%} is the OS faulting in 88 MB of new "
        f"pages), {rows[1].median_s * 1e3:.1f} ms writing into reused ones (`out=`, the "
        f"kernel alone: {rows[1].median_s * 1e9 / M:.1f} ns per configuration); "
        f"{ratio:.0f}x faster than numpy "
        f"({rows[2].median_s * 1e3:.0f} ms). {feasible:.1%} of the batch can hover; "
        f"reasons agree on {same.mean():.6%} of the rows, values to "
        f"{max(err.values()):.1e} relative. Without the joint statics (the issue's four "
        f"quantities): {lean_rows[1].median_s * 1e3:.1f} ms reused, "
        f"{lean_rows[0].median_s * 1e3:.1f} ms fresh, "
        f"{lean_rows[2].median_s / lean_rows[0].median_s:.0f}x faster than numpy."
    )
    box = hp.BoxParams.paper()
    plan = hp.plan_pivot(box)
    opt_rows = [
        timeit("optimize_grasp, symmetric, 0.5° (default)", lambda: hp.optimize_grasp(robot)),
        timeit(
            "optimize_grasp, every plan step (91)",
            lambda: hp.optimize_grasp(robot, box, plan, load_case="all"),
            repeats=5,
            warmup=1,
        ),
        timeit(
            "optimize_grasp, asymmetric, 0.5°",
            lambda: hp.optimize_grasp(robot, box, plan, symmetric=False),
            repeats=3,
            warmup=1,
        ),
    ]
    res = hp.optimize_grasp(robot, box, plan)
    asym = hp.optimize_grasp(robot, box, plan, symmetric=False)
    opt_notes = (
        f"\n\nDefault call: {len(res)} candidates ({res.counts()['feasible']} feasible), best q = "
        f"{np.round(res.q_best_deg, 2).tolist()} deg, J = {res.score_best:.4f}; asymmetric: "
        f"{len(asym)} candidates, best q = {np.round(asym.q_best_deg, 2).tolist()} deg, "
        f"J = {asym.score_best:.4f}. The default call includes the force plan (Clarabel)."
    )
    return (
        grid
        + "\n\n"
        + grid_lean
        + notes
        + "\n\n"
        + table("Grasp optimizer (paper box)", opt_rows, unit="ms")
        + opt_notes
        + "\n\n"
        + links_table()
    )


def links_table() -> str:
    """``optimize_grasp`` for the mission (every plan step, squeeze safety 3) at n = 4, 6, 8:
    the default method (grid for the quad, scalable search beyond) and, for the hexa, the
    exhaustive 0.5° grid it replaces (the same optimum)."""
    box = hp.BoxParams.paper()
    rows: list[Timing] = []
    found = []
    for n in (4, 6, 8):
        robot = hp.RobotParams.hydrus(n)
        plan = hp.plan_pivot(box, robot=robot, squeeze_safety=3.0)
        r = hp.optimize_grasp(robot, box, plan, load_case="all")
        found.append((n, r))
        rows.append(
            timeit(
                f"n = {n}: optimize_grasp ({r.inputs['method']}, every plan step)",
                lambda robot=robot, plan=plan: hp.optimize_grasp(robot, box, plan, load_case="all"),
                repeats=3,
                warmup=0,
            )
        )
    hexa = hp.RobotParams.hydrus(6)
    plan6 = hp.plan_pivot(box, robot=hexa, squeeze_safety=3.0)
    grid6 = hp.optimize_grasp(hexa, box, plan6, load_case="all", method="grid", max_seconds=1e9)
    rows.append(
        timeit(
            "n = 6: the exhaustive 0.5° grid",
            lambda: hp.optimize_grasp(
                hexa, box, plan6, load_case="all", method="grid", max_seconds=1e9
            ),
            repeats=1,
            warmup=0,
        )
    )
    lines = [
        f"n = {n}: {len(r)} candidates, q = {np.round(r.q_best_deg, 2).tolist()} deg, "
        f"J = {r.score_best:.6f}"
        for n, r in found
    ]
    same = bool(np.array_equal(grid6.q_best, found[1][1].q_best))
    notes = (
        "\n\n"
        + "; ".join(lines)
        + f". Hexa exhaustive grid: {len(grid6)} candidates, J = {grid6.score_best:.6f} "
        + f"({'the same optimum' if same else 'a different optimum'}). Limits: n = 6 ≤ 2 s, "
        + "n = 8 ≤ 10 s on 2 cores."
    )
    return table("Grasp optimizer for 4 to 8 links (mission loads)", rows, unit="ms") + notes


if __name__ == "__main__":
    print(main())
    sys.exit(0)
