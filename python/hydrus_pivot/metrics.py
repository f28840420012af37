"""Metrics of the pivot mission computed from a recorded trajectory (shared by the single
mission, each robot of a cooperative one and the campaign rows)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from . import _core
from .geometry import rotate
from .phases import in_phases, phase_index

__all__ = ["grasp_in_box", "max_tilt_deg", "pivot_metrics"]

FloatArray = npt.NDArray[np.float64]


def max_tilt_deg(traj: dict[str, FloatArray], link: int = 1) -> float:
    """Largest tilt of link ``link``'s z axis from the vertical over the run, degrees."""
    q = traj["link_quaternion"][:, link]  # x, y, z, w
    x, y = q[:, 0], q[:, 1]
    cos_tilt = 1.0 - 2.0 * (x * x + y * y)
    return float(np.degrees(np.arccos(np.clip(cos_tilt, -1.0, 1.0))).max())


def grasp_in_box(traj: dict[str, Any], robot: _core.RobotParams) -> FloatArray:
    """The end-effector spheres' midpoint in the box's frame (centre origin) at every sample,
    m: constant while the grasp holds, so its travel is the grasp's slip on the box."""
    t = traj["time"]
    ee = robot.to_dict()["end_effector"]
    ll, n = robot.link_length, robot.n_links
    head = traj["link_position"][:, 0] + rotate(
        traj["link_quaternion"][:, 0],
        np.broadcast_to([-ee["arm_length"], 0.0, ee["height"]], (len(t), 3)),
    )
    tail = traj["link_position"][:, n - 1] + rotate(
        traj["link_quaternion"][:, n - 1],
        np.broadcast_to([ll + ee["arm_length"], 0.0, ee["height"]], (len(t), 3)),
    )
    inv = traj["box_quaternion"] * np.array([-1.0, -1.0, -1.0, 1.0])
    out: FloatArray = rotate(inv, (head + tail) / 2 - traj["box_position"])
    return out


def pivot_metrics(
    traj: dict[str, Any], robot: _core.RobotParams, box: _core.BoxParams
) -> dict[str, Any]:
    """The pivot mission's metrics of one robot's trajectory (the keys and their meaning are
    :mod:`hydrus_pivot.experiments.pivot`'s): ``success``, the final phase and angle, the force
    and angle errors while pivoting, the slips, the thrust range, the tilt, the drifts, the
    estimated pivot and moment, the phase times and ``sim_duration_s``.

    ``box`` is the box as this robot grasps it (its ``grasp_from_end`` sets the grasp point);
    ``traj`` is ``Sim.run_mission``'s trajectory (or one robot's of a cooperative run).
    """
    t = traj["time"]
    phase = traj["ctrl_phase"].astype(int)
    pivoting = in_phases(phase, "pivot")
    flying = ~in_phases(phase, "ground")
    before_release = phase < phase_index("release")
    err = traj["ctrl_force_error"][pivoting]
    th_err = np.degrees(np.abs(traj["ctrl_theta_est"] - traj["box_angle"]))[pivoting]
    # The pivot edge (box coordinates (0, 0)) and the grasp midpoint on the box.
    half = np.array([box.length / 2, 0.0, box.height / 2])
    edge = traj["box_position"] + rotate(
        traj["box_quaternion"], np.broadcast_to(-half, (len(t), 3))
    )
    slip = np.linalg.norm((edge - edge[0])[before_release][:, :2], axis=1)
    nan = float("nan")
    in_box = grasp_in_box(traj, robot)
    moved = np.linalg.norm((in_box - in_box[0])[before_release], axis=1)
    grasp_slip = float(moved.max()) if moved.size else nan
    thrust = traj["thrust"][flying]
    # The rotors' own thrust, before the ground-effect gain (which may lift the applied thrust
    # above thrust_max near the ground while the motor is within its limits).
    motor = thrust / traj["ground_effect"][flying]
    target = np.c_[traj["ctrl_target_x"], traj["ctrl_target_y"], traj["ctrl_target_z"]]
    deviation = np.linalg.norm(traj["robot_position"] - target, axis=1)

    def drift(*phases: str) -> float:
        sel = in_phases(phase, *phases)
        return float(deviation[sel].max()) if sel.any() else float("nan")

    abort = traj["abort_reason"]
    final = float(np.degrees(traj["box_angle"][-1]))
    # The pivot the last force plan used against the true edge, at the last pivoting sample.
    last = int(np.flatnonzero(pivoting)[-1]) if pivoting.any() else len(t) - 1
    est_pivot = [float(traj["ctrl_pivot_x"][last]), float(traj["ctrl_pivot_z"][last])]
    pivot_err = float(np.hypot(est_pivot[0] - edge[last, 0], est_pivot[1] - edge[last, 2]))
    moments = traj["ctrl_est_moment"][: last + 1]
    moment = float(moments[-1]) if moments.size and np.isfinite(moments[-1]) else nan
    true_moment = box.mass * robot.gravity * box.length / 2
    grasp_lost = abort == "grasp lost" or grasp_slip > 0.02
    success = bool(
        traj["final_phase"] == "done" and final >= 88.0 and not grasp_lost and abort is None
    )
    return {
        "success": success,
        "final_phase": traj["final_phase"],
        "abort_reason": abort,
        "final_box_angle_deg": final,
        "max_force_error_n": float(np.nanmax(err)) if err.size else float("nan"),
        "rms_force_error_n": float(np.sqrt(np.nanmean(err**2))) if err.size else float("nan"),
        "max_theta_error_deg": float(th_err.max()) if th_err.size else float("nan"),
        "pivot_slip_m": float(slip.max()) if slip.size else nan,
        "grasp_slip_m": grasp_slip,
        "grasp_lost": bool(grasp_lost),
        "max_thrust_n": float(thrust.max()) if thrust.size else nan,
        "min_thrust_n": float(thrust.min()) if thrust.size else nan,
        "saturated": bool(
            (motor >= robot.thrust_max - 1e-9).any() or (motor <= robot.thrust_min + 1e-9).any()
        ),
        "max_tilt_deg": max_tilt_deg(traj),
        "estimated_pivot_m": est_pivot,
        "pivot_estimate_error_m": pivot_err,
        "estimated_box_moment_nm": moment,
        "box_moment_error_nm": moment - true_moment,
        "replans": int(traj["replans"]),
        "takeoff_drift_m": drift("takeoff", "hover"),
        "release_drift_m": drift("release"),
        "phase_times_s": {k: float(v) for k, v in traj["phase_times"].items()},
        "sim_duration_s": float(t[-1]),
    }
