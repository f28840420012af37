"""The grasp from flight (docs/physics.md §14): the robot starts away from the box, hovering or
standing, flies the planned approach with its grasp open, lands with its two spheres straddling
the chosen end of the box, closes its joints until both FT sensors feel the faces, raises the
squeeze to the plan's, verifies the grasp, and then holds it standing or pivots the box
(``then_pivot``).

Writes ``metrics.json``, ``trajectory.npz``, ``run.rrd``, ``grasp_approach.png`` (joint angles,
contact forces, the squeeze against the plan, the clearance to the box over time) and
``frames.png`` (four frames of the scene).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import _core, recording
from ..commands import Command, Context, Flags, Report, add_mcap, add_number, add_squeeze_safety
from ..commands.framework import number
from ..errors import InfeasibleError, InvalidParamsError
from ..geometry import end_effector_points, grasp_skew
from ..metrics import pivot_metrics
from ..phases import in_phases
from ..result import RunResult
from ..task import SQUEEZE_SAFETY, prepare_task
from .common import fly_mission, run_report, run_with_flags

__all__ = ["COMMAND", "measured_clearance", "path_clearance", "run"]

FloatArray = npt.NDArray[np.float64]

#: Where the robot starts by default: hovering 1.5 m beyond the box's far end, 1 m up (CoG).
DEFAULT_DISTANCE, DEFAULT_HEIGHT = 1.5, 1.0

#: Where a landed start stands: 2 m beyond the box's far end (CoG).
LANDED_DISTANCE = 2.0


def _rot_z(yaw: float) -> FloatArray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class _Geometry:
    """The robot's parts in numpy from ``RobotParams.to_dict()``: link frames from the joint
    angles, rotor guards, end-effector spheres (docs/physics.md §2)."""

    def __init__(self, robot: Mapping[str, Any]) -> None:
        self.l = float(robot["link_length"])
        links = robot["links"]
        self.n = len(links)
        (_, self.head), (_, self.tail) = end_effector_points(dict(robot))
        self.r = float(robot["end_effector"]["sphere_radius"])
        self.rotor = np.array([lk["rotor"] for lk in links], dtype=float)
        self.base = int(robot["baselink"]) - 1
        self.guard = float(robot["rotor_guard_radius"])
        self.leg = float(robot["leg_length"])

    def frames(self, q: Sequence[float]) -> tuple[FloatArray, FloatArray]:
        """Link origins (n, 3) and yaws (n,) in the root frame."""
        yaw = np.r_[0.0, np.cumsum(q)]
        o = np.zeros((self.n, 3))
        for i in range(1, self.n):
            o[i] = o[i - 1] + self.l * np.array([math.cos(yaw[i - 1]), math.sin(yaw[i - 1]), 0])
        return o, yaw

    def parts(
        self, origins: FloatArray, yaws: FloatArray, lift: float = 0.0
    ) -> dict[str, FloatArray]:
        """Segments (k, 2, 3), guard centres (n, 3), sphere centres (2, 3) of link frames."""

        def at(i: int, p: FloatArray) -> FloatArray:
            return np.asarray(origins[i] + _rot_z(float(yaws[i])) @ p, dtype=np.float64)

        ends = [at(i, np.array([self.l, 0.0, 0.0])) for i in range(self.n)]
        spheres = np.array([at(0, self.head), at(self.n - 1, self.tail)])
        segs = [(origins[i], ends[i]) for i in range(self.n)]
        segs += [(origins[0], spheres[0]), (ends[-1], spheres[1])]
        return {
            "segments": np.array(segs),
            "guards": np.array([at(i, self.rotor[i]) for i in range(self.n)]),
            "spheres": spheres,
        }

    def recorded(self, traj: Mapping[str, Any], k: int) -> dict[str, FloatArray]:
        """The parts at sample ``k`` of a recorded run, from its link poses (level links)."""
        quat = traj["link_quaternion"][k]
        yaws = 2.0 * np.arctan2(quat[:, 2], quat[:, 3])
        return self.parts(traj["link_position"][k], yaws)

    def clearance(
        self,
        parts: dict[str, FloatArray],
        box: Mapping[str, Any],
        box_pose: Sequence[float],
        beam: float,
    ) -> float:
        """The clearance of the parts other than the spheres to the box, m (:func:`_clearance`
        with this robot's radii and lowest point)."""
        lowest = _lowest(self, parts)
        sized = {**parts, "guard_radius": np.array(self.guard), "radius": np.array(self.r)}
        return _clearance(sized, box, box_pose, beam, lowest)[0]

    def at_cog(
        self, cog: FloatArray, yaw: float, q: Sequence[float], c: FloatArray
    ) -> dict[str, FloatArray]:
        """The parts in the world for the CoG at ``cog`` with the CoG frame at ``yaw``, the CoG
        at ``c`` in the root frame (the model's)."""
        o, yaws = self.frames(q)
        root_yaw = yaw - yaws[self.base]
        r = _rot_z(root_yaw)
        root = cog - r @ c
        return self.parts(root + o @ r.T, yaws + root_yaw)


def _rect_point(p: FloatArray, hx: float, hy: float) -> FloatArray:
    """Plan-view distance of points (…, 2) (box frame) to the rectangle |x| ≤ hx, |y| ≤ hy."""
    dx = np.maximum(np.abs(p[..., 0]) - hx, 0.0)
    dy = np.maximum(np.abs(p[..., 1]) - hy, 0.0)
    return np.hypot(dx, dy)


def _rect_segment(a: FloatArray, b: FloatArray, hx: float, hy: float) -> float:
    """Plan-view distance of segment a–b to the rectangle, by dense sampling (1 mm or finer)."""
    k = max(int(np.linalg.norm(b - a) / 5e-4) + 2, 2)
    t = np.linspace(0.0, 1.0, k)[:, None]
    return float(_rect_point(a + t * (b - a), hx, hy).min())


def _clearance(
    parts: dict[str, FloatArray],
    box: Mapping[str, Any],
    box_xy_yaw: Sequence[float],
    beam: float,
    lowest: float,
) -> tuple[float, float]:
    """(parts, spheres) clearance to the box lying flat at (x, y, yaw), m (as the planner
    defines it: plan view, combined with the gap above the box top)."""
    x, y, yaw = box_xy_yaw
    inv = _rot_z(-yaw)[:2, :2]
    hx, hy = box["length"] / 2.0, box["width"] / 2.0

    def to_box(p: FloatArray) -> FloatArray:
        return np.asarray((p[..., :2] - np.array([x, y])) @ inv.T, dtype=np.float64)

    seg = parts["segments"]
    d_parts = min(_rect_segment(to_box(a), to_box(b), hx, hy) - beam for a, b in seg)
    guard_r = parts.get("guard_radius", np.array(0.0))
    d_parts = min(d_parts, float(_rect_point(to_box(parts["guards"]), hx, hy).min() - guard_r))
    d_sph = float(_rect_point(to_box(parts["spheres"]), hx, hy).min()) - float(parts["radius"])
    dz = max(lowest - box["height"], 0.0)

    def combine(d: float) -> float:
        return math.hypot(dz, max(d, 0.0)) if dz > 0 else d

    return combine(d_parts), combine(d_sph)


def path_clearance(
    robot: _core.RobotParams,
    box: _core.BoxParams,
    plan: Mapping[str, Any],
    box_pose: Sequence[float],
    beam_radius: float = 0.02,
) -> FloatArray:
    """The clearance of the parts other than the spheres at every keyframe of an approach plan
    (``plan_approach``'s dict), recomputed in numpy from the robot's parameters (the parts, the
    distances; the CoG in the root frame is the model's), m, (K,).

    Below the standing height the legs hold the robot where it landed (as the planner takes it).
    """
    g = _Geometry(robot.to_dict())
    model = _core.RobotModel(robot)
    bd = box.to_dict()
    landed = np.asarray(plan["landed_cog"])
    out = []
    for p, yaw, q in zip(plan["position"], plan["yaw"], plan["joints"], strict=True):
        cog = landed if p[2] < landed[2] else np.asarray(p)
        parts = g.at_cog(cog, float(yaw), q, np.asarray(model.at(q).cog))
        out.append(g.clearance(parts, bd, box_pose, beam_radius))
    return np.array(out)


def _lowest(g: _Geometry, parts: dict[str, FloatArray]) -> float:
    """The robot's lowest point: its legs (below the link plane) or its spheres, m."""
    link_plane = float(parts["segments"][0, 0, 2])
    return min(link_plane - g.leg, float(parts["spheres"][:, 2].min()) - g.r)


def measured_clearance(
    traj: Mapping[str, Any],
    robot: _core.RobotParams,
    box_pose: Sequence[float],
    box: Any,
    beam_radius: float = 0.02,
) -> FloatArray:
    """The clearance of the parts other than the spheres in a recorded run, from the world's
    link poses, m, one per sample."""
    g = _Geometry(robot.to_dict())
    bd = box.to_dict()
    n = len(traj["link_position"])
    return np.array([g.clearance(g.recorded(traj, k), bd, box_pose, beam_radius) for k in range(n)])


def _start_pose(
    robot: _core.RobotParams, box: _core.BoxParams, start: Any, q0: FloatArray
) -> tuple[FloatArray, bool]:
    """The root pose ``[x, y, z, qx, qy, qz, qw]`` of the start and whether it is airborne."""
    model = _core.RobotModel(robot)
    c = model.at(q0)
    if isinstance(start, str):
        if start != "landed":
            raise InvalidParamsError(f"invalid start {start!r}: (x, y, z, yaw) or 'landed'")
        cog_xy = np.array([box.length + LANDED_DISTANCE, 0.0])
        yaw, airborne = 0.0, False
        z_root = robot.leg_length
    else:
        v = np.asarray(start, dtype=float)
        if v.shape != (4,) or not np.isfinite(v).all():
            raise InvalidParamsError(f"invalid start {start!r}: (x, y, z, yaw) in m and rad")
        cog_xy, yaw, airborne = v[:2], float(v[3]), True
        z_root = float(v[2]) - float(c.cog[2])
    r = _rot_z(yaw)
    root_xy = cog_xy - (r @ np.asarray(c.cog))[:2]
    quat = [0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)]
    return np.r_[root_xy, z_root, quat], airborne


def run(
    robot: _core.RobotParams | None = None,
    box: _core.BoxParams | None = None,
    *,
    start: tuple[float, float, float, float] | str | None = None,
    end: str = "far",
    seed: int = 0,
    then_pivot: bool = False,
    then_regrasp: bool = False,
    box_offset: tuple[float, float] = (0.0, 0.0),
    approach: dict[str, Any] | None = None,
    noise: bool = True,
    downwash_gain: float = 1.0,
    squeeze_safety: float = SQUEEZE_SAFETY,
    disturbances: list[dict[str, Any]] | None = None,
    max_duration: float = 150.0,
) -> RunResult:
    """Flies the grasp from flight; returns its metrics and trajectory.

    Args:
        robot: Robot parameters (default: the HYDRUS quad with end effectors).
        box: The box (default: the paper's), lying flat with its pivot edge at the origin.
        start: ``(x, y, z, yaw)``: hovering with the CoG there (m) and the root frame at that
            yaw (rad); ``"landed"``: standing 2 m beyond the far end; default hovering 1.5 m
            beyond the far end, 1 m up. The start shape is every joint at 90°.
        end: The box end to grasp, ``"far"`` or ``"near"``.
        seed: Noise seed.
        then_pivot: Pivot the box once the grasp verified (the far end only).
        then_regrasp: After the pivot's release and retreat, grasp the upright box again from
            flight at the end now on the ground (the regrasp; needs ``then_pivot``).
        box_offset: Where the robot believes the box lies minus where it lies, (x, y), m.
        approach: Overrides of ``ApproachParams`` fields.
        noise: Sensor noise on/off.
        downwash_gain: Rotor downwash on the box (0 off).
        squeeze_safety: The plan's squeeze safety factor.
        disturbances: Scripted wrenches, each the keywords of :meth:`Sim.add_disturbance`.
        max_duration: Simulated time limit, s.

    Raises:
        InvalidParamsError: For bad inputs.
        InfeasibleError: Before take-off: a box end the open shape cannot straddle (naming the
            width), no force plan or grasp, a start inside the box, a path too close to it.
    """
    robot = robot or _core.RobotParams.hydrus()
    box = box or _core.BoxParams.paper()
    params = _core.ApproachParams(**(approach or {}))
    model = _core.RobotModel(robot)
    # The straddle first: a box too wide for the open shape is refused naming its width.
    nj = len(robot.to_dict()["links"]) - 1
    q0 = np.full(nj, math.pi / 2)
    _check_straddle(robot, model, box, params)
    task = prepare_task(robot, box, None, squeeze_safety)
    pose, airborne = _start_pose(robot, box, start or _default_start(box), q0)
    sim = _core.SimParams().replace(seed=seed, noise=noise, downwash_gain=downwash_gain)
    world = _core.Sim(robot, box, sim, q0=q0, robot_pose=pose)
    if airborne:
        world.set_rotor_state(np.asarray(model.at(q0).hover_thrust))
    for d in disturbances or []:
        world.add_disturbance(**d)
    traj, wall = fly_mission(
        world,
        "grasp from flight",
        max_duration,
        task.plan.core,
        task.q,
        squeeze_safety=float(squeeze_safety),
        approach=params,
        end=end,
        then_pivot=then_pivot,
        box_offset=list(box_offset),
        then_regrasp=then_regrasp,
    )
    box_pose = (box.length / 2.0, 0.0, 0.0)
    clearance = measured_clearance(traj, robot, box_pose, box)
    metrics = _metrics(traj, robot, box, clearance, then_pivot) | {
        "wall_time_s": wall,
        "seed": seed,
    }
    inputs = {
        "robot": robot.to_dict(),
        "box": box.to_dict(),
        "start": list(start) if isinstance(start, tuple | list) else (start or "hovering"),
        "start_pose": pose.tolist(),
        "end": end,
        "seed": seed,
        "then_pivot": then_pivot,
        "then_regrasp": then_regrasp,
        "box_offset": list(box_offset),
        "approach": params.to_dict(),
        "noise": noise,
        "downwash_gain": downwash_gain,
        "squeeze_safety": squeeze_safety,
        "max_duration": max_duration,
    }
    arrays = {k: v for k, v in traj.items() if isinstance(v, np.ndarray)}
    plan = traj["approach"]["plan"]
    result = RunResult("grasp_approach", metrics, {"mission": arrays}, inputs, plan=task.plan)

    def write_plot(path: Any) -> None:
        from ..plots import plot_grasp_approach

        plot_grasp_approach(result, plan, clearance, path)

    def write_frames(path: Any) -> None:
        from ..plots import plot_scene_frames

        ok = "closed" if metrics["grasp_closed"] else "not closed"
        title = f"Grasp from flight of the {box.mass} kg box: {ok} (the scene of run.rrd)"
        plot_scene_frames([arrays], robot.to_dict(), box.to_dict(), path, title=title)

    def write_rrd(path: Any) -> None:
        recording.record_pivot(
            path,
            arrays,
            robot.to_dict(),
            box.to_dict(),
            task.plan.grasp_point,
            approach_path=np.asarray(plan["position"]),
        )

    result.artifacts.update(
        {"grasp_approach.png": write_plot, "frames.png": write_frames, "run.rrd": write_rrd}
    )
    return result


def _default_start(box: _core.BoxParams) -> tuple[float, float, float, float]:
    return (box.length + DEFAULT_DISTANCE, 0.0, DEFAULT_HEIGHT, 0.0)


def _check_straddle(
    robot: _core.RobotParams,
    model: _core.RobotModel,
    box: _core.BoxParams,
    params: _core.ApproachParams,
) -> None:
    """Raises InfeasibleError naming the width when the open shape cannot straddle the box."""
    ee = robot.to_dict()["end_effector"]
    if ee is None:
        raise InvalidParamsError("robot.end_effector: None (grasping needs end effectors)")
    need = box.width + 2 * ee["sphere_radius"] + 2 * params.opening
    widest = _core.max_separation(model)
    if need > widest:
        raise InfeasibleError(
            f"the open shape cannot straddle a box {box.width:.3f} m wide (box.width): the "
            f"spheres must open to {need:.3f} m apart, the widest they open is {widest:.3f} m"
        )


def _metrics(
    traj: dict[str, Any],
    robot: _core.RobotParams,
    box: _core.BoxParams,
    clearance: FloatArray,
    then_pivot: bool,
) -> dict[str, Any]:
    a = traj["approach"]
    plan = a["plan"]
    t = traj["time"]
    closed_at = a["closed_at"]
    phase = traj["ctrl_phase"]
    flying = in_phases(phase, "approach", "descend")
    before = t <= (closed_at if closed_at is not None else t[-1])
    bp = traj["box_position"]
    disturbance = float(np.linalg.norm(bp[before] - bp[0], axis=1).max())
    ee_err = skew = None
    if closed_at is not None:
        k = int(np.searchsorted(t, closed_at))
        spheres = _Geometry(robot.to_dict()).recorded(traj, k)["spheres"]
        ee_err = float(np.linalg.norm(spheres - np.asarray(plan["grasp_points"]), axis=1).max())
        skew = grasp_skew(traj, robot.to_dict(), k)
    check = a["check"]
    touch = a["touchdown_at"]
    out: dict[str, Any] = {
        "grasp_closed": closed_at is not None,
        "grasp_attempts": int(a["attempts"]),
        "approach_time_s": float(touch) if touch is not None else None,
        "closed_at_s": closed_at,
        "min_clearance_m": float(clearance[flying].min()) if flying.any() else None,
        "planned_min_clearance_m": float(plan["min_clearance"]),
        "box_disturbance_m": disturbance,
        "ee_position_error_m": ee_err,
        "grasp_skew_m": skew,
        "squeeze_error_fraction": None if check is None else float(check["squeeze_error"]),
        "verification": check,
        "failures": [{"time_s": t_, "reason": r} for t_, r in a["failures"]],
        "robot_box_contact_n": float(np.linalg.norm(traj["robot_box_force"], axis=1).max()),
        "planned_peak_tilt_deg": math.degrees(float(plan["peak_tilt"])),
        "abort_reason": traj["abort_reason"],
        "final_phase": traj["final_phase"],
        "phase_times": traj["phase_times"],
    }
    if traj.get("chained"):
        g = traj["chained"][0]
        check = g["check"]
        out["regrasp"] = {
            "grasp_closed": g["closed_at"] is not None,
            "grasp_attempts": int(g["attempts"]),
            "touchdown_at_s": g["touchdown_at"],
            "closed_at_s": g["closed_at"],
            "squeeze_error_fraction": None if check is None else float(check["squeeze_error"]),
            "failures": [{"time_s": t_, "reason": r} for t_, r in g["failures"]],
        }
    out["chain_error"] = traj.get("chain_error")
    if then_pivot:
        # The pivot's metrics over the run from the verified grasp on (they read a mission that
        # starts grasped).
        keep = t >= (closed_at if closed_at is not None else t[-1])
        part = {
            k: (v[keep] if isinstance(v, np.ndarray) and len(v) == len(t) else v)
            for k, v in traj.items()
        }
        out["pivot"] = pivot_metrics(part, robot, box)
    return out


def _arguments(p: argparse.ArgumentParser) -> None:
    add_mcap(p)
    p.add_argument(
        "--start",
        nargs=4,
        type=number(-100.0, 100.0),
        metavar=("X", "Y", "Z", "YAW"),
        help="hover start: the CoG at X Y Z and the root frame's YAW, m and rad (default 1.5 m "
        "beyond the far end, 1 m up; -100 <= each <= 100)",
    )
    p.add_argument("--landed", action="store_true", help="start standing 2 m beyond the far end")
    p.add_argument(
        "--end",
        choices=["far", "near"],
        default="far",
        help="the box end to grasp (default %(default)s)",
    )
    p.add_argument("--then-pivot", action="store_true", help="pivot the box once grasped")
    p.add_argument(
        "--then-regrasp",
        action="store_true",
        help="after the pivot, release and grasp the upright box again (with --then-pivot)",
    )
    add_number(
        p,
        "--opening",
        "gap between each sphere and its box face in the open shape",
        unit="m",
        within=(_core.ApproachParams, "opening"),
        default=_core.ApproachParams().opening,
    )
    add_squeeze_safety(p)
    p.add_argument("--no-noise", action="store_true", help="ideal sensors")


def _run(args: argparse.Namespace, ctx: Context) -> RunResult:
    """fly to the box, land around one end, close the grasp and verify it (then pivot)

    The grasp from flight: the robot starts hovering (or standing) away from the box, flies
    the planned approach with the grasp opened so that its spheres straddle the box end,
    descends onto its legs, closes its joints until both FT sensors feel the faces, raises
    the squeeze to the plan's and verifies it; a grasp that does not verify is tried again.
    With --then-pivot the pivoting mission follows. Writes metrics.json (grasp_closed,
    grasp_attempts, approach_time_s, min_clearance_m, box_disturbance_m,
    ee_position_error_m, grasp_skew_m, squeeze_error_fraction), run.rrd, grasp_approach.png,
    frames.png and trajectory.npz.
    """
    start: Any = "landed" if args.landed else (tuple(args.start) if args.start else None)
    return run_with_flags(
        run, args, ctx, ctx.robot, ctx.box, start=start, approach={"opening": args.opening}
    )


def _cm(v: float | None) -> str:
    return "-" if v is None else f"{v * 100:.2f} cm"


def _summary(result: RunResult, args: argparse.Namespace, ctx: Context) -> Report:
    m = result.metrics
    rows = [
        ("grasp closed", f"{m['grasp_closed']} in {m['grasp_attempts']} attempt(s)"),
        ("touch-down at", "-" if m["approach_time_s"] is None else f"{m['approach_time_s']:.1f} s"),
        (
            "min clearance (measured / planned)",
            f"{_cm(m['min_clearance_m'])} / {_cm(m['planned_min_clearance_m'])}",
        ),
        ("box disturbed by", _cm(m["box_disturbance_m"])),
        ("end-effector error", _cm(m["ee_position_error_m"])),
        ("spheres apart along the box", _cm(m["grasp_skew_m"])),
        (
            "squeeze error",
            "-" if m["squeeze_error_fraction"] is None else f"{m['squeeze_error_fraction']:.1%}",
        ),
    ]
    ok = m["grasp_closed"]
    if "pivot" in m:
        pm = m["pivot"]
        rows.append(
            (
                "pivot",
                f"success={pm['success']}, final angle "
                f"{pm['final_box_angle_deg']:.1f} deg, max force error "
                f"{pm['max_force_error_n']:.2f} N",
            )
        )
        ok = ok and bool(pm["success"])
    return run_report("Grasp from flight", rows, ctx.out, success=ok)


COMMAND: Command[RunResult] = Command(
    "grasp", Flags.ROBOT | Flags.BOX | Flags.SEED | Flags.OUT, _arguments, _run, _summary
)
