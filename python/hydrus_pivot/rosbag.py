"""A run as a ROS 2 bag: ``run.mcap`` with standard ROS 2 messages, for Foxglove, rviz2 and
``ros2 bag`` (the optional extra ``[ros]``: the ``mcap`` and ``mcap-ros2-support`` packages).

:func:`write_mcap` reads a run folder (``trajectory.npz`` and ``metrics.json``) and writes one
message per topic per recorded sample, stamped with the simulation clock (``header.stamp`` and
the log time: seconds since the run's start). Each trajectory group of the folder (``mission``
of a pivot, ``robot_0`` … of a cooperative run) has its topics under ``/<group>`` when the
folder holds more than one, at the root otherwise:

- ``/tf`` (``tf2_msgs/msg/TFMessage``): ``world`` → ``link1`` … ``linkN`` and, with a box,
  ``world`` → ``box`` (the poses of ``link_position``/``link_quaternion``, ``box_position``/
  ``box_quaternion``);
- ``/joint_states`` (``sensor_msgs/msg/JointState``): ``joint1`` … with angle, rate and torque;
- ``/end_effector/head``, ``/end_effector/tail`` (``geometry_msgs/msg/WrenchStamped``, frame
  ``world``): the contact force and torque on each end effector (``ee_force``, ``ee_torque``);
- ``/ft/head``, ``/ft/tail`` (``geometry_msgs/msg/WrenchStamped``): the FT sensors' readings
  (``ft_head``, ``ft_tail``: force then torque);
- ``/ground_wrench`` (``geometry_msgs/msg/WrenchStamped``, frame ``world``): the ground's force
  on the box;
- ``/rotor_thrust`` (``std_msgs/msg/Float64MultiArray``): each rotor's thrust, N;
- ``/phase`` (``std_msgs/msg/String``): the mission phase by name;
- ``/robot_description`` (``std_msgs/msg/String``, once, at the first sample): the robot's
  URDF (:func:`hydrus_pivot.interop.robot_urdf`) at its first recorded shape.

Units are SI, the frames those of docs/architecture.md §3 (world z up).
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from . import _core
from .errors import InvalidParamsError, OutputError
from .phases import PHASES
from .rundir import atomic_file

__all__ = ["MSGDEFS", "write_mcap"]

_RULE = "=" * 80

_TIME = "int32 sec\nuint32 nanosec"
_HEADER = "builtin_interfaces/Time stamp\nstring frame_id"
_VECTOR3 = "float64 x\nfloat64 y\nfloat64 z"
_QUATERNION = "float64 x\nfloat64 y\nfloat64 z\nfloat64 w"
_WRENCH = "geometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque"
_TRANSFORM = "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation"
_TRANSFORM_STAMPED = (
    "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform"
)
_LAYOUT = "std_msgs/MultiArrayDimension[] dim\nuint32 data_offset"
_DIMENSION = "string label\nuint32 size\nuint32 stride"


def _msgdef(main: str, *deps: tuple[str, str]) -> str:
    """A ROS 2 message definition with its dependencies, as MCAP's ``ros2msg`` encoding has it."""
    return main + "".join(f"\n{_RULE}\nMSG: {name}\n{text}" for name, text in deps)


#: The ROS 2 message definitions of the bag's topics (those of ROS 2's own packages).
MSGDEFS: dict[str, str] = {
    "tf2_msgs/msg/TFMessage": _msgdef(
        "geometry_msgs/TransformStamped[] transforms",
        ("geometry_msgs/TransformStamped", _TRANSFORM_STAMPED),
        ("std_msgs/Header", _HEADER),
        ("builtin_interfaces/Time", _TIME),
        ("geometry_msgs/Transform", _TRANSFORM),
        ("geometry_msgs/Vector3", _VECTOR3),
        ("geometry_msgs/Quaternion", _QUATERNION),
    ),
    "sensor_msgs/msg/JointState": _msgdef(
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
        "float64[] effort",
        ("std_msgs/Header", _HEADER),
        ("builtin_interfaces/Time", _TIME),
    ),
    "geometry_msgs/msg/WrenchStamped": _msgdef(
        "std_msgs/Header header\ngeometry_msgs/Wrench wrench",
        ("std_msgs/Header", _HEADER),
        ("builtin_interfaces/Time", _TIME),
        ("geometry_msgs/Wrench", _WRENCH),
        ("geometry_msgs/Vector3", _VECTOR3),
    ),
    "std_msgs/msg/Float64MultiArray": _msgdef(
        "std_msgs/MultiArrayLayout layout\nfloat64[] data",
        ("std_msgs/MultiArrayLayout", _LAYOUT),
        ("std_msgs/MultiArrayDimension", _DIMENSION),
    ),
    "std_msgs/msg/String": "string data",
}


def _stamp(t: float) -> dict[str, int]:
    ns = round(t * 1e9)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _vec(v: Any) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _wrench(t: float, force: Any, torque: Any, frame: str) -> dict[str, Any]:
    return {
        "header": {"stamp": _stamp(t), "frame_id": frame},
        "wrench": {"force": _vec(force), "torque": _vec(torque)},
    }


def _groups(npz: Path) -> dict[str, dict[str, np.ndarray]]:
    """The trajectory groups of a run folder's ``trajectory.npz`` that hold a robot."""
    with np.load(npz, allow_pickle=False) as z:
        flat = {k: np.asarray(z[k]) for k in z.files}
    groups: dict[str, dict[str, np.ndarray]] = {}
    for key, value in flat.items():
        group, _, name = key.partition("/")
        groups.setdefault(group, {})[name] = value
    return {g: t for g, t in groups.items() if "link_position" in t and "time" in t}


def _messages(
    traj: dict[str, np.ndarray], urdf: str, prefix: str
) -> Iterator[tuple[str, str, dict[str, Any], float]]:
    """(topic, datatype, message, time s) of one trajectory, in time order."""
    t = traj["time"]
    n = traj["link_position"].shape[1]
    has_box = "box_position" in traj
    joints = [f"joint{j + 1}" for j in range(n - 1)]
    for k, tk in enumerate(t):
        tk = float(tk)
        if k == 0:
            yield f"{prefix}/robot_description", "std_msgs/msg/String", {"data": urdf}, tk
        frames = [
            (f"link{i + 1}", traj["link_position"][k, i], traj["link_quaternion"][k, i])
            for i in range(n)
        ]
        if has_box:
            frames.append(("box", traj["box_position"][k], traj["box_quaternion"][k]))
        tf = {
            "transforms": [
                {
                    "header": {"stamp": _stamp(tk), "frame_id": "world"},
                    "child_frame_id": name,
                    "transform": {
                        "translation": _vec(p),
                        "rotation": {
                            "x": float(q[0]),
                            "y": float(q[1]),
                            "z": float(q[2]),
                            "w": float(q[3]),
                        },
                    },
                }
                for name, p, q in frames
            ]
        }
        yield f"{prefix}/tf", "tf2_msgs/msg/TFMessage", tf, tk
        if "joint_angle" in traj:
            js = {
                "header": {"stamp": _stamp(tk), "frame_id": ""},
                "name": joints,
                "position": [float(v) for v in traj["joint_angle"][k]],
                "velocity": [float(v) for v in traj["joint_rate"][k]],
                "effort": [float(v) for v in traj["joint_torque"][k]],
            }
            yield f"{prefix}/joint_states", "sensor_msgs/msg/JointState", js, tk
        for e, end in enumerate(("head", "tail")):
            if "ee_force" in traj:
                w = _wrench(tk, traj["ee_force"][k, e], traj["ee_torque"][k, e], "world")
                yield f"{prefix}/end_effector/{end}", "geometry_msgs/msg/WrenchStamped", w, tk
            if f"ft_{end}" in traj:
                ft = traj[f"ft_{end}"][k]
                w = _wrench(tk, ft[:3], ft[3:], f"end_effector_{end}")
                yield f"{prefix}/ft/{end}", "geometry_msgs/msg/WrenchStamped", w, tk
        if "ground_force" in traj:
            w = _wrench(tk, traj["ground_force"][k], np.zeros(3), "world")
            yield f"{prefix}/ground_wrench", "geometry_msgs/msg/WrenchStamped", w, tk
        thrust = [float(v) for v in traj["thrust"][k]]
        dim = {"label": "rotor", "size": len(thrust), "stride": len(thrust)}
        msg = {"layout": {"dim": [dim], "data_offset": 0}, "data": thrust}
        yield f"{prefix}/rotor_thrust", "std_msgs/msg/Float64MultiArray", msg, tk
        if "ctrl_phase" in traj:
            phase = {"data": PHASES[int(traj["ctrl_phase"][k])]}
            yield f"{prefix}/phase", "std_msgs/msg/String", phase, tk


def write_mcap(run: str | Path, path: str | Path | None = None) -> Path:
    """Writes the run folder ``run`` as a ROS 2 bag (the topics of the module docs).

    Args:
        run: A run folder with ``trajectory.npz`` and ``metrics.json`` (any command's).
        path: The ``.mcap`` file (default ``run/run.mcap``); written whole or not at all.

    Returns:
        The path written.

    Raises:
        OutputError: ``run`` is not a run folder, or its trajectory holds no robot.
        ImportError: The ``[ros]`` extra is not installed (``pip install 'hydrus-pivot[ros]'``).
    """
    try:
        from mcap_ros2.writer import Writer
    except ImportError as e:  # pragma: no cover - the extra is in [test]
        raise ImportError(
            "writing MCAP needs the [ros] extra: pip install 'hydrus-pivot[ros]'"
        ) from e
    run = Path(run)
    npz, metrics = run / "trajectory.npz", run / "metrics.json"
    if not npz.is_file() or not metrics.is_file():
        raise OutputError(f"{run}: not a run folder (no trajectory.npz and metrics.json)")
    groups = _groups(npz)
    if not groups:
        raise OutputError(f"{run}: its trajectory.npz holds no robot (no link_position)")
    inputs = json.loads(metrics.read_text()).get("inputs", {})
    robot_dict = inputs.get("robot")
    try:
        robot = (
            _core.RobotParams.from_dict(robot_dict) if robot_dict else _core.RobotParams.hydrus()
        )
    except InvalidParamsError as e:
        raise OutputError(f"{metrics}: the robot of the run cannot be read: {e}") from None
    from .interop import robot_urdf

    out = Path(path) if path is not None else run / "run.mcap"
    with atomic_file(out) as tmp, tmp.open("wb") as f:
        writer = Writer(f)
        schemas = {name: writer.register_msgdef(name, text) for name, text in MSGDEFS.items()}
        for group, traj in groups.items():
            q0 = [float(v) for v in traj["joint_angle"][0]] if "joint_angle" in traj else None
            urdf = robot_urdf(robot, q0)
            prefix = f"/{group}" if len(groups) > 1 else ""
            for topic, datatype, message, t in _messages(traj, urdf, prefix):
                ns = round(t * 1e9)
                writer.write_message(
                    topic, schemas[datatype], message, log_time=ns, publish_time=ns
                )
        writer.finish()  # type: ignore[no-untyped-call]
    return out
