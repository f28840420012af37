"""The ``hydrus-pivot`` command line.

Every subcommand prints a short human-readable result (or JSON with ``--json``), exits 0 on
success, 1 with one ``hydrus-pivot: error: ...`` line on a HydrusError, and 2 on bad flags.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from . import _core
from .errors import HydrusError

Handler = Callable[[argparse.Namespace], int]


def _robot_from_args(args: argparse.Namespace) -> _core.RobotParams:
    """Robot parameters from ``--robot PATH`` or the preset flags."""
    if getattr(args, "robot", None):
        robot = _core.RobotParams.from_toml(args.robot)
        if getattr(args, "no_end_effectors", False):
            robot = robot.replace(end_effector=None)
        return robot
    return _core.RobotParams.hydrus(
        n_links=getattr(args, "n_links", 4),
        end_effectors=not getattr(args, "no_end_effectors", False),
    )


def _fmt(values: Any, digits: int = 4) -> str:
    return np.array2string(np.asarray(values, dtype=float), precision=digits, suppress_small=True)


def _cmd_model(args: argparse.Namespace) -> int:
    robot = _robot_from_args(args)
    model = _core.RobotModel(robot)
    q = args.q if args.q is not None else [2 * np.pi / robot.n_links] * robot.n_joints
    c = model.at(q)
    summary = {
        "q_rad": c.q.tolist(),
        "total_mass_kg": c.total_mass,
        "cog_root_m": c.cog.tolist(),
        "inertia_cog_kgm2": c.inertia.tolist(),
        "rotor_positions_cog_m": c.rotor_positions.tolist(),
        "hover_thrust_n": c.hover_thrust.tolist(),
        "thrust_variance_n2": c.thrust_variance,
        "authority_nm": c.authority.tolist(),
        "fc_t_min_nm": c.fc_t_min,
        "fc_rp_min_nm": c.fc_rp_min,
        "joint_torque_nm": c.joint_torque.tolist(),
        "feasible": c.is_feasible,
        "infeasible_reason": c.infeasible_reason,
    }
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    ee = "with end effectors" if robot.has_end_effectors else "no end effectors"
    print(f"HYDRUS {robot.n_links}-link model ({ee}) at q = {_fmt(c.q)} rad")
    print(f"  total mass       {c.total_mass:.5f} kg")
    print(f"  CoG (root frame) {_fmt(c.cog, 5)} m")
    print(f"  inertia (C)      {_fmt(c.inertia.diagonal(), 5)} kg m^2 (diagonal)")
    print(f"  hover thrust     {_fmt(c.hover_thrust)} N (sum {c.hover_thrust.sum():.4f} N)")
    print(f"  thrust variance  {c.thrust_variance:.5f} N^2")
    print(f"  authority        {_fmt(c.authority)} N m (roll, pitch, yaw)")
    print(f"  fc_t_min         {c.fc_t_min:.4f} N m")
    print(f"  fc_rp_min        {c.fc_rp_min:.4f} N m")
    print(f"  joint torque     {_fmt(c.joint_torque)} N m")
    print(f"  feasible         {'yes' if c.is_feasible else 'no: ' + str(c.infeasible_reason)}")
    return 0


def _add_robot_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", metavar="PATH", help="robot parameters (TOML); default: HYDRUS quad")
    p.add_argument("--n-links", type=int, default=4, help="links of the HYDRUS preset (default 4)")
    p.add_argument("--no-end-effectors", action="store_true", help="remove the two end effectors")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="hydrus-pivot",
        description="Aerial pivoting with the HYDRUS multilink drone: model, plan, simulate.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_core.__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("model", help="mass properties, hover thrust and feasibility at q")
    p.add_argument(
        "--q", type=float, nargs="+", metavar="RAD", help="joint angles, rad (default 2π/n each)"
    )
    _add_robot_flags(p)
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(handler=_cmd_model)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``hydrus-pivot``; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    handler: Handler = args.handler
    try:
        return handler(args)
    except HydrusError as e:
        print(f"hydrus-pivot: error: {e}", file=sys.stderr)
        return 1
    except OSError as e:
        print(f"hydrus-pivot: error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
