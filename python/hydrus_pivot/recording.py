"""Rerun recordings of runs: the 3-D scene under ``world/``, time series under ``plots/``.

Everything is written in columns (one ``send_columns`` call per entity and signal) on the
``sim_time`` timeline in integer nanoseconds (each sample time rounded to the nearest ns, so
samples on the recording grid, every 10 ms by default, stay exactly on it), with a default
blueprint: the 3-D view over the mission phase by name, next to the time-series views.
Open a recording with ``rerun run.rrd`` (the viewer ships with ``rerun-sdk``).

The mission phase (:data:`PHASES`) is logged three ways: ``plots/phase`` holds its index as a
step plot (its view's title lists index and name) and a text log of the names at each change;
``plots/phase_name`` holds the name as a text document, so the view under the scene shows the
phase at the time cursor.
"""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ._core import PHASES
from .geometry import box_lowest, end_effector_points, guard_circle, rotate
from .phases import phase_index

if TYPE_CHECKING:
    import rerun.blueprint as rrb

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "APPLICATION_ID",
    "BOX_COLOR",
    "PWM_CURVE",
    "ROBOT_COLORS",
    "blueprint",
    "record_cooperative",
    "record_pivot",
    "sim_time_ns",
    "thrust_to_pwm",
    "use_recording_id",
]

#: The application id of every recording: the viewer keys the default blueprint by it, so
#: every run opens in the same layout.
APPLICATION_ID = "hydrus_pivot"

#: The recording id :func:`record_pivot` uses when none is passed (see :func:`use_recording_id`).
_RECORDING_ID: ContextVar[str | None] = ContextVar("hydrus_pivot_recording_id", default=None)


@contextmanager
def use_recording_id(recording_id: str) -> Iterator[None]:
    """Recordings written in the block without an explicit id get ``recording_id``.

    A recording id tells the viewer which data belong together: two files with the same id
    open as one recording. Every run has its own (a campaign gives each row a stable one, derived
    from the row), all share :data:`APPLICATION_ID`.
    """
    token = _RECORDING_ID.set(recording_id)
    try:
        yield
    finally:
        _RECORDING_ID.reset(token)


#: Robot r's colour in a cooperative recording (RGB, 0-255), cycling: ``ROBOT_COLORS[r % 4]``.
ROBOT_COLORS = ((60, 120, 220), (220, 90, 60), (60, 180, 90), (170, 90, 200))

#: The box's colour (RGB, 0-255).
BOX_COLOR = (200, 150, 80)

#: The lab's thrust–PWM curve at 25.2 V (``MotorInfo.yaml``): f = 0.1 (c2 X² + c1 X) + c0, X in %.
PWM_CURVE = (0.07983707, -6.627443098, 12.3593793)


def thrust_to_pwm(thrust: npt.ArrayLike) -> FloatArray:
    """PWM duty (%) that the spinal firmware sends for a thrust (N), inverting the lab's curve."""
    c2, c1, c0 = PWM_CURVE
    f = np.asarray(thrust, dtype=np.float64)
    disc = c1 * c1 - 4.0 * c2 * 10.0 * (c0 - f)
    return (-c1 + np.sqrt(np.maximum(disc, 0.0))) / (2.0 * c2)


def sim_time_ns(time: npt.ArrayLike) -> npt.NDArray[np.timedelta64]:
    """Sample times in seconds as integer nanoseconds (rounded to the nearest ns).

    The simulator's times are sums of float steps (2.049999999… s for 2.05 s); rerun truncates
    float seconds to ns, which would put such samples 1 ns off the recording grid.
    """
    t = np.asarray(time, dtype=np.float64)
    return np.round(t * 1e9).astype(np.int64).astype("timedelta64[ns]")


def phase_legend() -> str:
    """``"0 ground, 1 takeoff, …"``: the index of each mission phase and its name."""
    return ", ".join(f"{i} {name}" for i, name in enumerate(PHASES))


def blueprint() -> rrb.Blueprint:
    """The default layout: the 3-D scene over the current phase and the phase changes, left;
    thrust, PWM, force, box angle, cone margin, the pivot estimate and the phase index over
    time, right."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin="/world", name="scene"),
                rrb.Horizontal(
                    rrb.TextDocumentView(origin="/plots/phase_name", name="mission phase (now)"),
                    rrb.TextLogView(origin="/plots/phase", name="mission phase changes"),
                ),
                row_shares=[5, 1],
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/plots/thrust", name="rotor thrust [N]"),
                rrb.TimeSeriesView(origin="/plots/pwm", name="PWM duty [%]"),
                rrb.TimeSeriesView(origin="/plots/force", name="end-effector force [N]"),
                rrb.TimeSeriesView(origin="/plots/box_angle", name="box angle [deg]"),
                rrb.TimeSeriesView(origin="/plots/cone_margin", name="friction-cone margin [N]"),
                rrb.TimeSeriesView(
                    origin="/plots/pivot_estimate", name="pivot edge − believed [mm]"
                ),
                rrb.TimeSeriesView(
                    origin="/plots/phase",
                    name=f"mission phase ({phase_legend()})",
                    axis_y=rrb.ScalarAxis(range=(-0.5, len(PHASES) - 0.5)),
                ),
            ),
            column_shares=[3, 2],
        )
    )


def _record_estimate(rec: Any, columns: Any, traj: dict[str, Any]) -> None:
    """The online pivot estimate, when the run has one: the estimated pivot edge and the one the
    force plan uses as moving points (world/estimate/...), the final fit's arc, the pivot's
    time series in mm from the believed edge (plots/pivot_estimate) and the estimator's state
    (plots/estimator: radius, arc covered, standard deviation, moment, re-plans)."""
    import rerun as rr

    est_x = np.asarray(traj.get("ctrl_est_pivot_x", []), dtype=np.float64)
    if not (est_x.size and np.isfinite(est_x).any()):
        return
    y = float(traj["box_position"][0, 1])
    est = np.c_[est_x, np.full(len(est_x), y), traj["ctrl_est_pivot_z"]]
    plan = np.c_[traj["ctrl_pivot_x"], np.full(len(est_x), y), traj["ctrl_pivot_z"]]
    columns("world/estimate/pivot", rr.Points3D.columns(positions=np.nan_to_num(est)))
    columns("world/estimate/plan_pivot", rr.Points3D.columns(positions=plan))
    rec.log(
        "world/estimate/pivot",
        rr.Points3D.from_fields(radii=[0.012], colors=[[230, 60, 200]]),
        static=True,
    )
    rec.log(
        "world/estimate/plan_pivot",
        rr.Points3D.from_fields(radii=[0.008], colors=[[60, 200, 230]]),
        static=True,
    )
    # The final fit's arc, from the angle the grasp point started at to the last one.
    phase = np.asarray(traj["ctrl_phase"]).astype(int)
    held = np.flatnonzero(phase <= PHASES.index("release"))
    k = int(held[-1]) if held.size else len(est_x) - 1
    c, r = (float(est_x[k]), float(traj["ctrl_est_pivot_z"][k])), float(traj["ctrl_est_radius"][k])
    if np.isfinite([*c, r]).all():
        phi = np.linspace(0.0, np.pi / 2 + 0.2, 64)
        arc = np.c_[c[0] + r * np.cos(phi), np.full(64, y), c[1] + r * np.sin(phi)]
        rec.log(
            "world/estimate/arc_fit",
            rr.LineStrips3D([arc], colors=[[230, 60, 200]]),
            static=True,
        )
    for name, key in (
        ("pivot_estimate/x", "ctrl_est_pivot_x"),
        ("pivot_estimate/z", "ctrl_est_pivot_z"),
        ("pivot_estimate/plan_x", "ctrl_pivot_x"),
        ("pivot_estimate/plan_z", "ctrl_pivot_z"),
    ):
        mm = (np.asarray(traj[key], dtype=np.float64) - traj[key][0]) * 1000.0
        columns(f"plots/{name}", rr.Scalars.columns(scalars=mm))
    for name, key in (
        ("radius_m", "ctrl_est_radius"),
        ("arc_deg", "ctrl_est_arc_deg"),
        ("sigma_m", "ctrl_est_sigma"),
        ("moment_nm", "ctrl_est_moment"),
        ("replans", "ctrl_replans"),
    ):
        columns(
            f"plots/estimator/{name}",
            rr.Scalars.columns(scalars=np.asarray(traj[key], dtype=np.float64)),
        )


def _log_scene(rec: Any, box: dict[str, Any]) -> None:
    """Logs the static scene of a pivot recording (``rec``, a ``rerun.RecordingStream``): z-up
    world axes, the ground and the box's shape (``box``: ``BoxParams.to_dict()``, m); the box's
    pose is logged per time step."""
    import rerun as rr

    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log(
        "world/ground",
        rr.Boxes3D(
            centers=[[0.5, 0, -0.005]], half_sizes=[[2.5, 2.0, 0.005]], colors=[[90, 90, 90]]
        ),
        static=True,
    )
    half = [box["length"] / 2, box["width"] / 2, box["height"] / 2]
    rec.log(
        "world/box",
        rr.Boxes3D(half_sizes=[half], colors=[list(BOX_COLOR)], fill_mode="solid"),
        static=True,
    )


def _stream(
    path: str | Path | None,
    kind: str,
    recording_id: str | None,
    spawn: bool = False,
    layout: bool = True,
) -> Any:
    """A recording stream of a run of ``kind`` with the project's application id, saving to
    ``path`` (or streaming to a spawned viewer); ``layout``: with the pivot's default
    blueprint (:func:`blueprint`), else the viewer's own layout."""
    import rerun as rr

    rid = recording_id or _RECORDING_ID.get() or f"{kind}-{uuid.uuid4().hex[:12]}"
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=rid)
    bp = blueprint() if layout else None
    if spawn:
        rec.spawn(default_blueprint=bp)
    else:
        assert path is not None
        rec.save(str(path), default_blueprint=bp)
    return rec


def _log_robot(
    rec: Any,
    columns: Any,
    traj: dict[str, Any],
    robot: dict[str, Any],
    base: str,
    colors: tuple[list[int], list[int]],
    contacts: str,
    thrust_arrows: bool,
) -> None:
    """Logs one robot under ``base``: its links with their rotor guards (``colors``: link,
    guard), optionally the rotor thrust arrows (2 cm per N), the end-effector spheres and the
    contact forces on them under ``contacts`` (5 cm per N)."""
    import rerun as rr

    t = np.asarray(traj["time"], dtype=np.float64)
    n = len(robot["links"])
    ll = robot["link_length"]
    lq, lp = traj["link_quaternion"], traj["link_position"]
    for i in range(n):
        entity = f"{base}/link_{i + 1}"
        rec.log(
            entity,
            rr.Boxes3D(
                centers=[[ll / 2, 0, 0]], half_sizes=[[ll / 2, 0.015, 0.01]], colors=[colors[0]]
            ),
            static=True,
        )
        circle = guard_circle(robot, i)
        rec.log(f"{entity}/guard", rr.LineStrips3D([circle], colors=[colors[1]]), static=True)
        columns(entity, rr.Transform3D.columns(translation=lp[:, i], quaternion=lq[:, i]))
    if thrust_arrows:
        for i in range(n):
            rotor = np.asarray(robot["links"][i]["rotor"], dtype=np.float64)
            origin = lp[:, i] + rotate(lq[:, i], np.broadcast_to(rotor, (len(t), 3)))
            axis = rotate(lq[:, i], np.broadcast_to([0.0, 0.0, 1.0], (len(t), 3)))
            vectors = axis * traj["thrust"][:, i : i + 1] * 0.02
            columns(f"{base}/thrust_{i + 1}", rr.Arrows3D.columns(origins=origin, vectors=vectors))
    ee = robot["end_effector"]
    for k, (link, p) in enumerate(end_effector_points(robot)):
        name = ("head", "tail")[k]
        pos = lp[:, link] + rotate(lq[:, link], np.broadcast_to(p, (len(t), 3)))
        columns(f"{base}/ee_{name}", rr.Points3D.columns(positions=pos))
        rec.log(
            f"{base}/ee_{name}",
            rr.Points3D.from_fields(radii=[ee["sphere_radius"]], colors=[[240, 240, 240]]),
            static=True,
        )
        columns(
            f"{contacts}/ee_{name}",
            rr.Arrows3D.columns(origins=pos, vectors=traj["ee_force"][:, k] * 0.05),
        )


def _log_box(rec: Any, columns: Any, traj: dict[str, Any], box: dict[str, Any]) -> None:
    """The static scene (:func:`_log_scene`), the box's pose and the ground's reaction on it."""
    import rerun as rr

    _log_scene(rec, box)
    columns(
        "world/box",
        rr.Transform3D.columns(translation=traj["box_position"], quaternion=traj["box_quaternion"]),
    )
    columns(
        "world/contacts/ground",
        rr.Arrows3D.columns(
            origins=np.nan_to_num(traj["ground_point"]), vectors=traj["ground_force"] * 0.05
        ),
    )


def _log_thrust(columns: Any, traj: dict[str, Any], base: str = "plots") -> None:
    """Each rotor's thrust (N) and PWM duty (%) as time series under ``base``."""
    import rerun as rr

    for i in range(traj["thrust"].shape[1]):
        columns(f"{base}/thrust/rotor_{i + 1}", rr.Scalars.columns(scalars=traj["thrust"][:, i]))
        columns(
            f"{base}/pwm/rotor_{i + 1}",
            rr.Scalars.columns(scalars=thrust_to_pwm(traj["thrust"][:, i])),
        )


def record_pivot(
    path: str | Path | None,
    traj: dict[str, Any],
    robot: dict[str, Any],
    box: dict[str, Any],
    plan_grasp_point: FloatArray,
    *,
    spawn: bool = False,
    recording_id: str | None = None,
    approach_path: FloatArray | None = None,
) -> Path | None:
    """Writes the pivot mission's recording (or streams it to a spawned viewer).

    Args:
        path: The ``.rrd`` file to write (ignored with ``spawn``).
        traj: The mission trajectory (``Sim.run_mission`` output).
        robot: ``RobotParams.to_dict()``.
        box: ``BoxParams.to_dict()``.
        plan_grasp_point: The plan's grasp points p_R(θ) relative to the pivot, (N, 2) (x, z).
        spawn: Open the Rerun viewer and stream to it instead of writing a file.
        recording_id: Recording id (default: the one set by :func:`use_recording_id`, else a
            new random one, so that two runs never merge into one recording in the viewer).
        approach_path: The grasp from flight's planned CoG path, world, m, (K, 3), drawn as
            ``world/plan/approach_path``.

    Returns:
        The path written, or None when streaming.
    """
    import rerun as rr

    t = np.asarray(traj["time"], dtype=np.float64)
    rec = _stream(path, "pivot", recording_id, spawn)
    if approach_path is not None:
        rec.log(
            "world/plan/approach_path",
            rr.LineStrips3D([np.asarray(approach_path)], colors=[[230, 160, 40]]),
            static=True,
        )
    out = None if spawn else Path(str(path))
    t_ns = sim_time_ns(t)
    idx = [rr.TimeColumn("sim_time", duration=t_ns)]

    def columns(entity: str, cols: Any) -> None:
        rec.send_columns(entity, indexes=idx, columns=cols)

    _log_box(rec, columns, traj, box)
    colors = ([60, 120, 220], [120, 170, 240])
    _log_robot(rec, columns, traj, robot, "world/robot", colors, "world/contacts", True)
    path_w = np.c_[plan_grasp_point[:, 0], np.zeros(len(plan_grasp_point)), plan_grasp_point[:, 1]]
    rec.log(
        "world/plan/grasp_path", rr.LineStrips3D([path_w], colors=[[80, 220, 120]]), static=True
    )
    _record_estimate(rec, columns, traj)
    _log_thrust(columns, traj)
    for name in ("x", "z"):
        columns(
            f"plots/force/{name}/measured", rr.Scalars.columns(scalars=traj[f"ctrl_f_hat_{name}"])
        )
        columns(
            f"plots/force/{name}/target", rr.Scalars.columns(scalars=traj[f"ctrl_f_plan_{name}"])
        )
    columns("plots/box_angle/true", rr.Scalars.columns(scalars=np.degrees(traj["box_angle"])))
    columns(
        "plots/box_angle/estimated", rr.Scalars.columns(scalars=np.degrees(traj["ctrl_theta_est"]))
    )
    mu = float(box["mu"])
    g = traj["ground_force"]
    margin = np.minimum(-g[:, 0] + mu * g[:, 2], g[:, 0] + mu * g[:, 2])
    columns("plots/cone_margin", rr.Scalars.columns(scalars=margin))
    # The phase as its index (a step plot), and by name at each change: a text log entry and
    # the text document that the view under the scene shows at the time cursor.
    phase = np.asarray(traj["ctrl_phase"]).astype(int)
    rec.log(
        "plots/phase",
        rr.SeriesLines(names="phase index", interpolation_mode="StepAfter"),
        static=True,
    )
    columns("plots/phase", rr.Scalars.columns(scalars=phase.astype(np.float64)))
    change = np.r_[0, np.flatnonzero(np.diff(phase)) + 1]
    names = [PHASES[k] for k in phase[change]]
    at_change = [rr.TimeColumn("sim_time", duration=t_ns[change])]
    rec.send_columns("plots/phase", indexes=at_change, columns=rr.TextLog.columns(text=names))
    rec.send_columns(
        "plots/phase_name",
        indexes=at_change,
        columns=rr.TextDocument.columns(text=names, media_type=["text/plain"] * len(names)),
    )
    rec.flush()
    rec.disconnect()
    return out


def record_lift(
    path: str | Path,
    traj: dict[str, Any],
    robot: dict[str, Any],
    box: dict[str, Any],
    lift_height: float,
    *,
    recording_id: str | None = None,
) -> Path:
    """Writes a lift's recording: the scene of :func:`record_pivot` (the box, the ground's
    reaction, the robot with its thrust arrows, end effectors and contact forces) and the time
    series ``plots/thrust``, ``plots/pwm``, ``plots/box_clearance/{lowest,goal}`` (the box's
    lowest corner above the ground and the goal ``lift_height``, m) and
    ``plots/squeeze/{head,tail}`` (the FT sensors' force, N).

    Returns:
        The path written.
    """
    import rerun as rr

    rec = _stream(path, "lift", recording_id, layout=False)
    t = np.asarray(traj["time"], dtype=np.float64)
    idx = [rr.TimeColumn("sim_time", duration=sim_time_ns(t))]

    def columns(entity: str, cols: Any) -> None:
        rec.send_columns(entity, indexes=idx, columns=cols)

    _log_box(rec, columns, traj, box)
    colors = ([60, 120, 220], [120, 170, 240])
    _log_robot(rec, columns, traj, robot, "world/robot", colors, "world/contacts", True)
    _log_thrust(columns, traj)
    lowest = box_lowest(traj, box)
    columns("plots/box_clearance/lowest", rr.Scalars.columns(scalars=lowest))
    columns("plots/box_clearance/goal", rr.Scalars.columns(scalars=np.full(len(t), lift_height)))
    for name in ("head", "tail"):
        force = np.linalg.norm(traj[f"ft_{name}"][:, :3], axis=1)
        columns(f"plots/squeeze/{name}", rr.Scalars.columns(scalars=force))
    rec.flush()
    rec.disconnect()
    return Path(path)


def record_cooperative(
    path: str | Path,
    trajs: list[dict[str, Any]],
    robot: dict[str, Any],
    box: dict[str, Any],
    *,
    recording_id: str | None = None,
) -> Path:
    """Writes a cooperative run's recording: the box, the ground and every robot under
    ``world/robot_<r>/`` (links with their rotor guards, end-effector spheres, the contact
    forces on them under ``world/robot_<r>/contacts/``), the ground's reaction under
    ``world/contacts/ground``; time series under ``plots/robot_<r>/`` (thrust, the force on the
    box against the plan), ``plots/box_angle/true`` and each robot's estimate while it carries
    the box, ``plots/box_angle/estimated/robot_<r>`` (degrees).

    Args:
        path: The ``.rrd`` file to write.
        trajs: Each robot's mission trajectory (``_core.fly_cooperative`` output).
        robot: ``RobotParams.to_dict()`` (every robot's).
        box: ``BoxParams.to_dict()``.
        recording_id: Recording id (default: the one set by :func:`use_recording_id`, else a
            new random one).

    Returns:
        The path written.
    """
    import rerun as rr

    rec = _stream(path, "cooperative", recording_id, layout=False)
    out = Path(path)
    t = np.asarray(trajs[0]["time"], dtype=np.float64)
    idx = [rr.TimeColumn("sim_time", duration=sim_time_ns(t))]

    def columns(entity: str, cols: Any) -> None:
        rec.send_columns(entity, indexes=idx, columns=cols)

    first = trajs[0]
    _log_box(rec, columns, first, box)
    columns("plots/box_angle/true", rr.Scalars.columns(scalars=np.degrees(first["box_angle"])))
    n = len(robot["links"])
    for r, traj in enumerate(trajs):
        # Each robot's θ̂ while it carries the box (after the release it follows the retreat).
        held = np.asarray(traj["ctrl_phase"]) < phase_index("release")
        rec.send_columns(
            f"plots/box_angle/estimated/robot_{r}",
            indexes=[rr.TimeColumn("sim_time", duration=sim_time_ns(t[held]))],
            columns=rr.Scalars.columns(scalars=np.degrees(traj["ctrl_theta_est"][held])),
        )
        color = list(ROBOT_COLORS[r % len(ROBOT_COLORS)])
        base = f"world/robot_{r}"
        _log_robot(rec, columns, traj, robot, base, (color, color), f"{base}/contacts", False)
        for i in range(n):
            columns(
                f"plots/robot_{r}/thrust/rotor_{i + 1}",
                rr.Scalars.columns(scalars=traj["thrust"][:, i]),
            )
        for name in ("x", "z"):
            columns(
                f"plots/robot_{r}/force/{name}/measured",
                rr.Scalars.columns(scalars=-traj[f"ctrl_f_hat_{name}"]),
            )
            columns(
                f"plots/robot_{r}/force/{name}/target",
                rr.Scalars.columns(scalars=-traj[f"ctrl_f_plan_{name}"]),
            )
        columns(
            f"plots/robot_{r}/phase",
            rr.Scalars.columns(scalars=np.asarray(traj["ctrl_phase"], dtype=np.float64)),
        )
    rec.flush()
    rec.disconnect()
    return out
