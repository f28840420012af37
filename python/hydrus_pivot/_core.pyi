"""Typed stubs of the compiled module ``hydrus_pivot._core``.

Units are SI (m, kg, s, N, N·m, rad). Positions of parts are in the robot's root frame (link 1's
frame); inertia, rotor positions, the allocation and external wrenches are in the CoG frame C
(origin at the centre of mass, axes of the baselink). Arrays are float64 numpy arrays.
"""

from collections.abc import Callable
from os import PathLike
from typing import Any, Self, final

import numpy as np
import numpy.typing as npt

ArrayLike = npt.ArrayLike
"""Anything ``numpy.asarray`` accepts (lists, tuples, arrays of any numeric dtype)."""
FloatArray = npt.NDArray[np.float64]

__version__: str
GRAVITY: float
"""Standard gravity used throughout (the lab's model code), m/s²."""
PHASES: list[str]
"""The pivot mission's phase names, indexed by the number logged in ``ctrl_phase``."""

class _Params:
    """The protocol every parameter class shares (not a runtime class: each class has these).

    Instances are immutable and validated at construction; fields read as attributes. Missing
    fields take their defaults; unknown names, wrong types and out-of-range values raise
    :class:`~hydrus_pivot.errors.InvalidParamsError` naming the field path (``lqi.z[1]``).
    """

    def __init__(self, **fields: Any) -> None:
        """The defaults with ``fields`` replaced (as :meth:`replace` does)."""
    def __eq__(self, value: object, /) -> bool: ...
    @classmethod
    def from_toml(cls, path: str | PathLike[str]) -> Self:
        """Loads and validates a TOML file (missing keys take their defaults).

        Raises:
            InvalidParamsError: Naming the field path for bad values, wrong array lengths or
                unknown keys, or naming ``path`` when the file cannot be read.
        """
    @classmethod
    def from_toml_str(cls, text: str) -> Self:
        """Like :meth:`from_toml` but from TOML text."""
    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Self:
        """Builds from a dict with the TOML layout (the inverse of :meth:`to_dict`)."""
    @classmethod
    def ranges(cls) -> dict[str, tuple[float, float, str]]:
        """The physical range of each numeric field: ``{path: (lo, hi, unit)}``.

        ``[*]`` in a path stands for every element of an array. Values outside are refused with
        the range in the message; the table is also in docs/physics.md §10.
        """
    def to_toml(self) -> str:
        """TOML text that round-trips through :meth:`from_toml_str`."""
    def to_dict(self) -> dict[str, Any]:
        """Every field as plain Python values, in declaration order."""
    def replace(self, **changes: Any) -> Self:
        """A validated copy with the named fields replaced.

        Nested dicts merge field by field: ``flight.replace(lqi={"z": [10, 20, 10]})`` changes
        ``lqi.z`` and keeps ``lqi.roll_pitch``. Any other value (number, list, ``None``)
        replaces the field whole, so ``robot.replace(end_effector=None)`` removes the end
        effectors.
        """

@final
class RobotParams(_Params):
    """Parameters of a HYDRUS-type planar multilink robot (validated at construction).

    The default is the lab's quad ``default_mode_201907`` (lumped per link exactly as the lab's
    model code lumps its URDF) plus the paper's two end effectors (assumed dimensions, see
    docs/physics.md §2). Example: ``robot.replace(thrust_max=18.0, end_effector={"arm_angle":
    0.2})``.
    """

    link_length: float
    """Joint-to-joint link length, m."""
    links: list[dict[str, Any]]
    """Per-link lumped bodies, head to tail: ``name``, ``mass`` kg, ``com`` m (link frame),
    ``inertia`` ``[ixx, iyy, izz, ixy, ixz, iyz]`` kg·m², ``rotor`` m, ``rotor_direction`` ±1."""
    m_f_rate: float
    """Rotor drag-moment rate κ, m (yaw moment σ κ F per rotor)."""
    gravity: float
    """Gravitational acceleration, m/s²."""
    thrust_min: float
    """Minimum rotor thrust, N."""
    thrust_max: float
    """Maximum rotor thrust, N."""
    joint_min: float
    """Lower joint limit, rad."""
    joint_max: float
    """Upper joint limit, rad."""
    joint_effort: float
    """Joint servo effort limit, N·m."""
    joint_velocity: float
    """Joint servo velocity limit, rad/s."""
    baselink: int
    """Baselink as a 1-based link number (2: the flight controller's link)."""
    rotor_guard_radius: float
    """Radius of each rotor guard in the link plane, m."""
    rotor_radius: float
    """Propeller radius, m."""
    leg_length: float
    """Landing-leg length below the link plane, m."""
    end_effector: dict[str, Any] | None
    """The two end effectors (``arm_length`` m, ``arm_angle`` rad, ``height`` m,
    ``sphere_radius`` m, ``mass`` kg, ``friction`` μ_ee), or None without them."""

    @classmethod
    def hydrus(cls, n_links: int | None = None, end_effectors: bool | None = None) -> Self:
        """The HYDRUS preset with ``n_links`` links built from the lab's link modules.

        Args:
            n_links: Number of links (>= 3; None: 4, the lab's quad); 6 is the hexa preset.
            end_effectors: Fit the two end effectors (arm, FT sensor, soft sphere; None: True).

        Raises:
            InvalidParamsError: If ``n_links < 3``.
        """
    def to_urdf(self, q: ArrayLike | None = None) -> str:
        """The robot as a URDF (:func:`hydrus_pivot.interop.robot_urdf`); the inverse of
        :meth:`from_urdf`. ``q``: the shape the collision frames are checked at, rad."""
    def to_mjcf(self, q: ArrayLike | None = None, box: BoxParams | None = None) -> str:
        """The robot at ``q`` (rad), with ``box`` if given, as a MuJoCo model
        (:func:`hydrus_pivot.interop.robot_mjcf`)."""
    @classmethod
    def from_urdf(
        cls,
        source: str | PathLike[str],
        base: RobotParams | None = None,
        names: dict[str, Any] | None = None,
    ) -> Self:
        """A robot read from a URDF (the convention of docs/architecture.md §13): URDF text
        (starting with ``<``) or the path of a file.

        The chain of revolute joints about z gives the links (every fixed part lumped into its
        link by the parallel-axis theorem), the link length and the joint limits; the frames
        ``thrust1`` … the rotors, ``end_effector1``/``2`` the end effectors. What URDF does not
        hold (thrust limits, drag rate, radii, leg length, baselink, gravity, rotor spin
        directions, the spheres' friction) comes from ``base`` (None: the HYDRUS preset with
        that many links). ``names`` maps another URDF's frame names: ``{"rotor": "prop_{k}",
        "end_effectors": ["ee_left", "ee_right"]}`` (either key may be left out).

        Raises:
            InvalidParamsError: Naming the element and attribute (``link 'link3': inertial/mass``)
                for what is not URDF or not the convention; an error from a file starts with
                its path.
            OSError: The file cannot be read.
        """
    @property
    def n_links(self) -> int:
        """Number of links n."""
    @property
    def n_joints(self) -> int:
        """Number of joints n - 1."""
    def default_shape(self) -> list[float]:
        """The regular-polygon shape: every joint at 2π/n rad, clamped into the joint limits."""
    @property
    def link_masses(self) -> list[float]:
        """Lumped link masses without end effectors, kg."""
    @property
    def has_end_effectors(self) -> bool:
        """Whether the two end effectors are fitted."""

@final
class BoxParams(_Params):
    """The box to pivot: lying along +x with its pivot edge at x = 0 (validated).

    The default is the paper's box (:meth:`paper`); ``BoxParams(mass=1.3)`` changes one field.
    """

    length: float
    """Length along the box axis, m (the paper's "height" when upright)."""
    width: float
    """Width across the two grasped side faces (y), m."""
    height: float
    """Thickness in the pivot plane (z when lying flat), m."""
    mass: float
    """Mass, kg (uniform density: CoM at the geometric centre)."""
    mu: float
    """Box-ground Coulomb friction coefficient μ."""
    grasp_from_end: float
    """Grasp point's distance from the far end along the axis, m (at mid-thickness)."""

    @classmethod
    def paper(cls) -> Self:
        """The paper's box (Sec. VII-C); its values are the defaults."""

@final
class Configuration:
    """The model evaluated at one joint vector (immutable snapshot)."""

    @property
    def q(self) -> FloatArray:
        """Joint angles, rad, shape (n-1,)."""
    @property
    def total_mass(self) -> float:
        """Total mass M including end effectors, kg."""
    @property
    def cog(self) -> FloatArray:
        """Centre of mass in the root frame, m, shape (3,)."""
    @property
    def cog_yaw(self) -> float:
        """Yaw of the CoG frame C (the baselink's) in the root frame, rad."""
    @property
    def inertia(self) -> FloatArray:
        """Inertia about the CoG in frame C, kg·m², shape (3, 3)."""
    @property
    def link_origins(self) -> FloatArray:
        """Link frame origins in the root frame, m, shape (n, 3)."""
    @property
    def link_yaws(self) -> FloatArray:
        """Link frame yaws in the root frame, rad, shape (n,)."""
    @property
    def rotor_positions(self) -> FloatArray:
        """Rotor thrust points relative to the CoG in frame C, m, shape (n, 3)."""
    @property
    def rotor_positions_root(self) -> FloatArray:
        """Rotor thrust points in the root frame, m, shape (n, 3)."""
    @property
    def allocation(self) -> FloatArray:
        """Allocation Q of eq. (3), shape (4, n): rows roll, pitch, yaw torque per N, thrust."""
    @property
    def external_force(self) -> FloatArray:
        """External force on the robot used for the hover thrust, frame C, N, shape (3,)."""
    @property
    def external_torque(self) -> FloatArray:
        """External torque about the CoG used for the hover thrust, frame C, N·m, shape (3,)."""
    @property
    def hover_thrust(self) -> FloatArray:
        """Hover thrust F = Q⁻¹[-τ_ext; Mg - f_ext,z] (eq. 3; minimum-norm for n > 4), N, (n,).

        For a singular Q the pseudo-inverse solution (as the lab's code) and
        ``infeasible_reason == "singular allocation"``.
        """
    @property
    def thrust_variance(self) -> float:
        """Population variance of the hover thrust, N²."""
    @property
    def authority(self) -> FloatArray:
        """Control authority mt(q): largest symmetric roll, pitch, yaw torque, N·m, shape (3,).

        Zero for infeasible configurations; closed form for 4 rotors, an LP for more.
        """
    @property
    def fc_t_min(self) -> float:
        """The lab's fc_t_min (nearest face of the torque zonotope), N·m."""
    @property
    def fc_rp_min(self) -> float:
        """The lab's fc_rp_min (2-D roll/pitch version), N·m."""
    @property
    def is_feasible(self) -> bool:
        """Whether the configuration can hover (limits, collisions, allocation, thrust)."""
    @property
    def infeasible_reason(self) -> str | None:
        """Human-readable first reason, e.g. ``"thrust out of limits: rotor 2 at 21.300 N"``."""
    @property
    def infeasible_kind(self) -> str | None:
        """``"joint limit"``, ``"self-collision"``, ``"singular allocation"``,
        ``"thrust out of limits"`` or None."""
    @property
    def ee_positions(self) -> FloatArray | None:
        """Head and tail end-effector sphere centres in the root frame, m, shape (2, 3)."""
    @property
    def ee_jacobians(self) -> FloatArray | None:
        """Planar Jacobians of both sphere centres, shape (2, 2, n+2).

        Columns: [x_root, y_root, yaw_root, q_1, ..., q_{n-1}]; rows: x, y.
        """
    @property
    def joint_torque(self) -> FloatArray:
        """Static joint torques holding the shape in hover (drag moments), N·m, shape (n-1,)."""

@final
class RobotModel:
    """The configuration-dependent rigid-body model of a robot (eq. (3)-(6) inputs)."""

    def __new__(cls, robot: RobotParams) -> Self: ...
    @property
    def params(self) -> RobotParams:
        """The parameters the model was built from."""
    @property
    def n_links(self) -> int:
        """Number of links n."""
    def at(
        self,
        q: ArrayLike,
        external_force: ArrayLike | None = None,
        external_torque: ArrayLike | None = None,
    ) -> Configuration:
        """Evaluates the model at joint vector ``q``.

        Args:
            q: Joint angles, rad, shape (n-1,).
            external_force: External force on the robot, frame C, N, shape (3,).
            external_torque: External torque about the CoG, frame C, N·m, shape (3,).

        Raises:
            InvalidParamsError: For a wrong shape or non-finite values (naming the argument).
        """
    def evaluate_grid(
        self, q_batch: ArrayLike, out: dict[str, Any] | None = None, joint_torque: bool = True
    ) -> dict[str, Any]:
        """Evaluates the model at every row of a batch of joint vectors (the free-grid evaluator).

        The same values as :meth:`at` without an external wrench, row by row (same checks in
        the same order, same closed-form authority), computed in parallel in Rust with the GIL
        released and no allocation per row; for the quad a vectorised kernel.

        Args:
            q_batch: Joint angles, rad, shape (M, n-1).
            out: A previous result for a batch of the same size whose arrays are overwritten
                in place and returned (saves allocating, and faulting in, fresh memory when
                sweeping batch after batch).
            joint_torque: Whether to compute the hover joint statics; ``False`` leaves the key
                out and skips their computation and a quarter of the memory written.

        Returns:
            ``hover_thrust`` (M, n) N (eq. 3), ``thrust_variance`` (M,) N², ``authority``
            (M, 3) N·m (roll, pitch, yaw; 0 when infeasible), ``feasible`` (M,) bool,
            ``reason_code`` (M,) uint8 indexing ``reason_names`` (``""``, ``"joint limit"``,
            ``"self-collision"``, ``"singular allocation"``, ``"thrust out of limits"``) and
            ``joint_torque`` (M, n-1) N·m (hover statics: the rotor drag moments; only with
            ``joint_torque=True``).

        Raises:
            InvalidParamsError: For a wrong shape or a non-finite value (naming
                ``q_batch[i, j]``), or an ``out`` array of the wrong shape or type.
        """
    def link_bodies(self) -> list[dict[str, Any]]:
        """Per-link lumped bodies (end effectors merged in): ``mass`` kg, ``com`` (3,) m in the
        link frame, ``inertia`` (3, 3) kg·m² about the com in link axes."""
    def joint_torques(self, q: ArrayLike, ee_forces: ArrayLike) -> FloatArray:
        """Static joint torques (eq. 5) with forces on the head and tail end effectors.

        The hover thrust balances the vertical force and all moments; an in-plane net force is
        carried by a small tilt of the thrust, shared by the rotors in proportion to their
        thrust, so the robot is in exact quasi-static equilibrium.

        Args:
            q: Joint angles, rad, shape (n-1,).
            ee_forces: Forces acting on the head and tail spheres, root frame, N, shape (2, 3).

        Returns:
            Joint torques the servos apply, N·m, shape (n-1,).
        """

def plan_pivot(
    robot: RobotParams,
    box_params: BoxParams,
    mu: float,
    step_deg: float,
    grasp_from_end: float,
    v_eps: float,
    w_r: ArrayLike,
    w_delta: ArrayLike,
    warm_start: str,
    squeeze_safety: float,
    min_margin: float,
    min_normal: float,
    solver: str,
) -> PivotPlan:
    """The sequential force plan; use :func:`hydrus_pivot.plan_pivot`.

    μ_ee (the squeeze) and gravity come from ``robot``, the values the simulator uses.
    Releases the GIL while solving.

    Raises:
        InvalidParamsError: Naming the field for a bad input (``robot.end_effector`` when the
            robot has none).
        InfeasibleError: Naming θ when a step has no solution.
    """

def plan_pivot_multi(
    robot: RobotParams,
    box_params: BoxParams,
    points: ArrayLike,
    limits: ArrayLike | None,
    squeeze_max: ArrayLike | None,
    pivot: str,
    pivot_point: ArrayLike,
    pivot_limit: ArrayLike | None,
    pivot_squeeze_max: float | None,
    mu: float,
    step_deg: float,
    v_eps: float,
    w_r: ArrayLike,
    w_delta: ArrayLike,
    warm_start: str,
    squeeze_safety: float,
    min_margin: float,
    min_normal: float,
    solver: str,
    share_weight: float,
    polygon_sides: int,
) -> dict[str, Any]:
    """The k-contact force plan (docs/physics.md §9.3): the sequential QP of
    :func:`plan_pivot` with k grasps on the box and a ground, grasp or no pivot.

    Args:
        robot: Gives μ_ee (the squeeze) and gravity.
        box_params: The box (mass, size; the ground pivot's μ is ``mu``).
        points: Grasp points in box coordinates, m, shape (k, 2).
        limits: Each grasp's force envelope ``(c_x, c_z, r)``, N, shape (k, 3): the disc
            ``|f - c| <= r`` of forces on the box (``c = (0, -m_r g)``, ``r`` the robot's
            total thrust); ``None``: unlimited.
        squeeze_max: Largest squeeze per end effector of each grasp, N, shape (k,); ``None``:
            unbounded.
        pivot: ``"ground"`` (the box's edge on the ground), ``"grasp"`` (a grasp holds the
            pivot, in the air) or ``"none"``.
        pivot_point: The pivot grasp's point in box coordinates, m, shape (2,) (used with
            ``pivot="grasp"``).
        pivot_limit: The pivot grasp's envelope ``(c_x, c_z, r)``, N, or ``None``.
        pivot_squeeze_max: The pivot grasp's largest squeeze per end effector, N, or ``None``.
        mu: Box-ground friction coefficient.
        step_deg: Angle step, degrees (divides 90).
        v_eps: Reward on the friction residual ε.
        w_r: Penalty on each grasp force, 1/N, shape (2, 2).
        w_delta: Penalty on each grasp force's change between steps, 1/N, shape (2, 2).
        warm_start: ``"zero"`` or ``"solve"``.
        squeeze_safety: Safety factor on the squeeze (>= 1).
        min_margin: Smallest friction residual ε, N.
        min_normal: Smallest ground normal force, N.
        solver: ``"clarabel"``, or ``"exact"`` (one unlimited grasp on the ground only).
        share_weight: Weight of the load-sharing term, 1/N.
        polygon_sides: Sides of the polygons standing for the envelope discs (>= 4).

    Returns:
        Arrays per step (n steps): ``angle`` rad (n,); ``grasp_force`` N (n, k, 2);
        ``pivot_force`` N (n, 2); ``friction_residual`` N (n,); ``grasp_point`` m (n, k, 2);
        ``pivot_point`` m (n, 2); ``box_com`` m (n, 2); ``squeeze_force`` N (n, k);
        ``pivot_squeeze`` N (n,); ``utilisation`` of each envelope (n, k); ``iterations``
        (n,); ``status`` (list of n str); ``solve_time`` s (n,). Releases the GIL while solving.

    Raises:
        InvalidParamsError: Naming the field for a bad input.
        InfeasibleError: Naming θ and the conflicting constraints (e.g. a grasp's force limit).
    """

def optimize_grasp(
    model: RobotModel,
    box_params: BoxParams,
    angle: ArrayLike,
    grasp_force: ArrayLike,
    squeeze_force: ArrayLike,
    load_case: str,
    symmetric: bool,
    resolution_deg: float,
    weights: tuple[float, float, float, float],
    thrust_margin: float,
    beam_radius: float,
    authority_combine: str,
    reference_q: ArrayLike | None = None,
    progress: Callable[[int, int], object] | None = None,
    method: str | None = None,
    max_seconds: float = 60.0,
) -> dict[str, Any]:
    """The grasp optimizer as a dict of arrays; use :func:`hydrus_pivot.optimize_grasp`.

    ``method`` is ``"auto"`` (None), ``"grid"`` or ``"search"``; the dict's ``method`` is the
    one used. A search estimated to take longer than ``max_seconds`` s is refused
    (``InvalidParamsError`` naming ``resolution_deg``, with the estimate).

    Args:
        model: The robot model (with end effectors).
        box_params: The box.
        angle: Plan angles θ, rad, shape (N,).
        grasp_force: Plan grasp forces f_R on the box (x, z), N, shape (N, 2).
        squeeze_force: Plan squeeze force per end effector, N, shape (N,).
        load_case: ``"worst"`` (largest |f_R|) or ``"all"`` (every step).
        symmetric: Mirror-symmetric family (S = 0) or the asymmetric search.
        resolution_deg: Grid step of the free joints, degrees.
        weights: (λ_var, λ_mt, λ_sum, λ_τ).
        thrust_margin: Thrust margin, N.
        beam_radius: Half-width of links and arms for the box check, m.
        authority_combine: ``"mean"`` or ``"min"``.
        reference_q: Reference configuration of the authority scales, rad (None: 2π/n).

    Releases the GIL while running.

    Raises:
        InvalidParamsError: Naming the field for a bad input.
        InfeasibleError: With the count per reason when no candidate is feasible.
    """

def capability(
    model: RobotModel,
    box_params: BoxParams,
    squeeze_safety: float = 3.0,
    resolution_deg: float = 0.5,
    thrust_margin: float = 1.0,
    method: str | None = None,
    mass_tolerance: float = 0.01,
    progress: Callable[[int, int], object] | None = None,
) -> dict[str, Any]:
    """Lift and pivot mass limits of one box shape; use :func:`hydrus_pivot.capability.limits`.

    Returns ``{"lift": limit, "pivot": limit, "ratio": float}``, each limit a dict with
    ``mass`` kg, ``next_mass`` kg (the first infeasible mass), ``binding`` (str), ``q`` rad (or
    None) and ``checks`` (every mass checked: ``mass``, ``violation``, ``q``, ``counts``,
    ``message``). Releases the GIL while running.
    """

def lift_check(
    model: RobotModel,
    box_params: BoxParams,
    squeeze_safety: float = 3.0,
    thrust_margin: float = 1.0,
    progress: Callable[[int, int], object] | None = None,
) -> dict[str, Any]:
    """Whether the box can be lifted at its mass: ``mass``, ``violation`` (None or the
    binding reason), ``q`` rad (None when infeasible), ``counts``, ``message``."""

def lift_statics(
    model: RobotModel,
    box_params: BoxParams,
    q: ArrayLike,
    squeeze_safety: float = 3.0,
    thrust_margin: float = 1.0,
) -> dict[str, Any]:
    """The statics of one lift; use :func:`hydrus_pivot.capability.lift_statics`."""

def grasp_placement(
    model: RobotModel, q: ArrayLike, box: BoxParams, theta: float = 0.0
) -> FloatArray:
    """Root pose that puts the two end-effector spheres on the box's side faces at the grasp.

    The sphere midpoint goes to the grasp point p_R(θ) (mid-thickness, ``grasp_from_end`` from
    the far end, box pivoting about the origin), the line between the spheres along world y
    (yaw from :func:`grasp_yaw`: the robot's CoG on the +x side), the robot level.

    Args:
        model: The robot model (with end effectors).
        q: Joint angles, rad, shape (n - 1,).
        box: The box.
        theta: Box angle θ, rad.

    Returns:
        ``[x, y, z, qx, qy, qz, qw]`` of the root (link 1) frame: position m (world), then the
        orientation quaternion (xyzw, a pure yaw).

    Raises:
        InvalidParamsError: If the robot has no end effectors (naming ``robot.end_effector``) or
            for a bad ``q``.
    """

def plan_approach(
    model: RobotModel,
    box: BoxParams,
    q_grasp: ArrayLike,
    start_root: ArrayLike,
    start_yaw: float,
    start_q: ArrayLike,
    box_pose: ArrayLike | None = None,
    end: str = "far",
    params: ApproachParams | dict[str, Any] | None = None,
    upright: bool = False,
) -> dict[str, Any]:
    """Plans the grasp from flight's approach (docs/physics.md §14); releases the GIL.

    Args:
        model: The robot.
        box: The box, lying flat.
        q_grasp: The grasp shape the closing aims at, rad, (n-1,).
        start_root: The root frame's start position, world, m, (3,).
        start_yaw: The root frame's start yaw, rad (level).
        start_q: The start shape, rad, (n-1,).
        box_pose: The box centre and axis yaw ``(x, y, yaw)`` (m, rad); default where a world
            puts it (its pivot edge at the origin).
        end: ``"far"`` (the +x end) or ``"near"``.
        params: Approach settings.
        upright: The box stands on an end face (as a pivot leaves it): the footprint is
            ``height × width``, ``box_pose`` its centre and the yaw of its x axis.

    Returns:
        ``time`` (K,) s, ``position`` (K, 3) CoG m, ``yaw`` (K,) CoG-frame rad, ``joints``
        (K, n-1) rad: the keyframes; ``q_open``, ``q_grasp``; ``descent_start``,
        ``touchdown_time``, ``duration`` s; ``landed_cog`` m, ``landed_yaw`` rad;
        ``grasp_root`` ``[x, y, z, qx, qy, qz, qw]``; ``grasp_points``, ``face_normals``
        (2, 3); ``clearance_time``, ``clearance``, ``sphere_clearance`` (samples, m);
        ``min_clearance`` m, ``peak_tilt`` rad, ``transit_z``, ``gate_z`` m.

    Raises:
        InvalidParamsError: For bad inputs (naming the field).
        InfeasibleError: A box the open shape cannot straddle (naming ``box.width``), spheres
            that standing miss the side faces (``box.height``), a start inside the box, or a
            path closer to the box than ``margin``.
    """

def plan_tumble(
    robot: RobotParams,
    box: BoxParams,
    q_grasp: ArrayLike,
    squeeze_safety: float | None = None,
    params: TumbleParams | dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Plans a tumble (docs/physics.md §16): the force plan 0 → 90° about e₀ and on about e₁ to
    the release angle, Clarabel on the k-contact QP with the robot's thrust disc and tilt cone;
    releases the GIL.

    Args:
        robot: The robot (its weight, thrust limit and parts for the clearance).
        box: The box, lying flat.
        q_grasp: The grasp shape, rad, (n-1,).
        squeeze_safety: The squeeze's safety factor (default the planner's).
        params: Tumble settings.

    Returns:
        ``angle`` rad (90° twice, once per edge), ``edge`` (0 or 1), ``grasp_force``,
        ``ground_force``, ``grasp_point``, ``box_com`` (N, 2) (world x–z relative to where e₀
        starts; N, m), ``friction_residual`` N, ``squeeze_force`` N, ``tilt`` rad,
        ``utilisation``, ``edge_moment`` N·m, ``regime`` (``lift``, ``hold_back``, ``push``
        per step), ``tip_angle`` and ``top_angle`` (CoG over e₀ and e₁, rad),
        ``release_angle`` rad, ``lands_grasped``, ``release_limit`` (what sets the release),
        ``clearance`` (K, 2) (θ rad, m), ``drop`` (``fall_angle`` rad, ``com_drop`` m,
        ``angular_speed`` rad/s, ``end_speed`` m/s), ``displacement`` (L + H, m), ``steps``.

    Raises:
        InvalidParamsError: Naming the field for a bad input.
        InfeasibleError: Naming the phase (``up``, ``over``) and the limit: the thrust disc,
            the tilt cone, the ground cone, the clearance before the CoG is over e₁, the drop.
    """

def plan_tumble_sequence(
    box: BoxParams,
    start: ArrayLike | None = None,
    tumbles: int | None = None,
    distance: float | None = None,
) -> dict[str, Any]:
    """The tumbles (and a final stand-up) that move a box lying at ``start`` (centre x, y m and
    axis yaw rad; default with its near edge at the origin) towards its near end by ``tumbles``
    tumbles or about ``distance`` m (docs/physics.md §16).

    Returns:
        ``tumbles``, ``stand_up``, ``direction`` (unit x, y), ``steps`` (each ``stand_up``,
        ``pivot`` (x, y) m and ``after`` pose), ``final_pose`` (``x``, ``y`` m, ``yaw`` rad,
        ``upright``), ``displacement`` m, ``goal_error`` m (distance left, signed).

    Raises:
        InvalidParamsError: Naming the field: neither or both of ``tumbles`` and ``distance``,
            a negative or non-finite distance, more than 50 tumbles.
    """

def max_separation(model: RobotModel) -> float:
    """The widest the two end-effector spheres open over the joint limits, centre to centre, m."""

def grasp_yaw(model: RobotModel, q: ArrayLike) -> float:
    """Root yaw of the grasp, rad: the sphere line along world y, the CoG on the +x side.

    Args:
        model: The robot model (with end effectors).
        q: Joint angles, rad, shape (n - 1,).

    Raises:
        InvalidParamsError: If the robot has no end effectors (naming ``robot.end_effector``) or
            for a bad ``q``.
    """

@final
class TumbleParams(_Params):
    """Settings of the tumble planner and of the tumble's switch and lowering
    (docs/physics.md §16)."""

    tilt_limit_deg: float
    """Largest tilt of the robot's thrust from vertical the plan may ask for, deg."""
    thrust_margin: float
    """Total rotor thrust the plan keeps in reserve below ``n · thrust_max``, N."""
    rotor_margin: float
    """Each rotor's reserve inside ``[thrust_min, thrust_max]`` at every step of the plan, N."""
    release_margin: float
    """Clearance the robot's parts keep from the box and its feet from the ground while it lowers
    the box, m: the grasp opens at the last angle that keeps it."""
    max_drop_rate: float
    """Largest angular speed at touch-down of a released box the plan accepts, rad/s."""
    clearance_step_deg: float
    """Step of the clearance samples over the lowering, deg."""
    over_smoothing: float
    """Factor on the plan's W_δ over the over phase (1: the up phase's)."""
    switch_time: float
    """Dwell at 90° while the planned force changes from e₀'s branch to e₁'s, s."""
    seat_from_deg: float
    """How far short of 90° the seat begins (θ_cmd holds, the tangential spring goes out, the
    force leads towards e₁'s), deg."""
    seat_lead: float
    """Fraction of the switch's force step the seat's force leads e₀'s hold-back by."""
    seat_ramp_time: float
    """Over how long the seat's lead comes in and the tangential spring goes out, s."""
    seat_tolerance_deg: float
    """θ̂ within this of 90° stands on the end face (the switch begins), deg."""
    seat_stall_deg: float
    """Or θ̂'s mean over ``seat_stall_time`` moving by at most this from the block before, deg."""
    seat_stall_time: float
    """The averaging time of the stall test, s."""
    seat_stall_from_deg: float
    """The stall test counts only within this of 90°, deg."""
    over_rate_deg: float
    """Rate of θ_cmd past the switch, deg/s."""
    lift_band_deg: float
    """Half-width of the band about 90° over which the grasp takes ``lift_share`` of the box's
    weight, deg (0: off)."""
    lift_share: float
    """Fraction of the box's weight the grasp carries at 90° within ``lift_band_deg``."""
    min_squeeze: float
    """Least squeeze per end effector, N."""

@final
class SimParams(_Params):
    """Everything about the simulated world that is not the robot or the box.

    Defaults: 1 kHz physics, the lab's simulated sensor noise, a 20 ms rotor lag, downwash and
    ground effect on; e.g. ``SimParams(seed=3, downwash_gain=0.0)``.
    """

    dt: float
    """Physics time step, s (<= 0.02)."""
    seed: int
    """Seed of every noise source."""
    solver_iterations: int
    """Rapier solver substeps per step (1..=64)."""
    contact_frequency: float
    """Contact constraint natural frequency, Hz."""
    contact_damping_ratio: float
    """Contact constraint damping ratio."""
    robot_friction: float
    """Friction coefficient of the robot's legs and links with the ground."""
    rotor_time_constant: float
    """First-order rotor thrust lag, s."""
    servo_kp: float
    """Joint servo stiffness, N·m/rad."""
    servo_kd: float
    """Joint servo damping, N·m·s/rad."""
    downwash_gain: float
    """Scale of the rotor downwash force on the box (0: off)."""
    jet_spread: float
    """Spreading rate of the downwash jet (radius growth per metre below the rotor)."""
    box_drag_coefficient: float
    """Drag coefficient of the box in the downwash."""
    air_density: float
    """Air density, kg/m³."""
    aero_rate: float
    """Rate at which downwash is recomputed, Hz."""
    ground_effect: bool
    """Ground-effect thrust gain near the ground on/off."""
    ground_effect_min_height: float
    """Height below which the ground-effect gain saturates, in rotor radii."""
    noise: bool
    """Sensor noise on/off."""
    mocap_rate: float
    """Motion-capture rate, Hz."""
    mocap_position_noise: float
    """Motion-capture position noise (standard deviation), m."""
    mocap_attitude_noise: float
    """Motion-capture attitude noise, rad."""
    mocap_velocity_noise: float
    """Motion-capture velocity noise, m/s."""
    mocap_angular_velocity_noise: float
    """Motion-capture angular-velocity noise, rad/s."""
    gyro_noise: float
    """Gyro noise, rad/s."""
    accel_noise: float
    """Accelerometer noise, m/s²."""
    encoder_resolution: float
    """Joint encoder resolution, rad."""
    ft_force_noise: float
    """FT sensor force noise, N."""
    ft_torque_noise: float
    """FT sensor torque noise, N·m."""
    ft_time_constant: float
    """FT sensor low-pass time constant, s."""

@final
class FlightParams(_Params):
    """Flight-controller parameters (defaults from the lab's configs where they exist)."""

    lqi: dict[str, Any]
    """LQI weights: ``z``, ``roll_pitch``, ``yaw`` each ``[p, d, i]``; input weight ``r``."""
    gain_rate: float
    """LQI gain redesign rate, Hz."""
    gain_recompute_threshold: float
    """Joint change that triggers an immediate redesign, rad."""
    xy_pid: list[float]
    """x/y position PID gains ``[p, i, d]`` (1/s², 1/s³, 1/s)."""
    xy_acc_limit: float
    """Limit of the commanded horizontal acceleration, m/s²."""
    xy_integral_limit: float
    """Limit of the x/y integrators, m·s."""
    tilt_limit: float
    """Limit of the roll/pitch targets, rad."""
    z_integral_limit: float
    """Limit of the LQI z integrator, m·s."""
    attitude_integral_limit: float
    """Limit of the LQI attitude integrators, rad·s."""
    integration_height: float
    """Integrators run only while the CoG is above this height, m."""
    attitude_filter_time_constant: float
    """Time constant of the motion-capture correction of the gyro attitude, s."""
    gyro_feedforward: bool
    """Gyroscopic feed-forward ω × Iω."""
    compensation: bool
    """Contact-wrench compensation (Sec. III-B)."""

    @classmethod
    def contact(cls) -> Self:
        """Gains for contact work: roll/pitch LQI weights 4000/250/20 (p, d, i) and x/y PID
        3.0/0.2/6.0. The lab's free-flight weights leave a ~0.3 s attitude lag that lets a push
        carry the robot on and back by several cm; these keep it under 2 cm."""

@final
class MissionParams(_Params):
    """Pivot-mission parameters (angles in degrees where the name says so)."""

    ground_time: float
    """Time on the ground building the squeeze, s."""
    takeoff_angle_deg: float
    """Box angle reached by the take-off along the grasp-point arc, degrees."""
    takeoff_time: float
    """Take-off duration, s."""
    hover_time: float
    """Hover hold before the pivot, s."""
    settle_force: float
    """Force error under which the contact counts as settled, N."""
    pivot_rate_deg: float
    """Pivot rate, degrees/s."""
    lookahead_deg: float
    """Lead of the commanded angle over the estimate, degrees."""
    end_angle_deg: float
    """Box angle at which the pivot ends, degrees."""
    release_time: float
    """Duration of the grip opening, s."""
    release_opening: float
    """How far the grip opens, rad."""
    retreat: list[float]
    """Retreat displacement, m (x, y, z)."""
    retreat_time: float
    """Retreat duration, s."""
    final_hover_time: float
    """Hover after the retreat, s."""
    phase_timeout: float
    """Longest any phase may take, s."""
    abort_tilt_deg: float
    """Abort above this tilt, degrees."""
    grasp_lost_fraction: float
    """Grasp counts as lost when an FT force falls below this fraction of the squeeze..."""
    grasp_lost_time: float
    """...for this long, s."""
    saturation_time: float
    """Abort when a rotor stays at its thrust limit this long, s."""
    admittance: bool
    """Admittance during the pivot (off: position control only)."""
    compliant_takeoff: bool
    """Keep the admittance on during take-off and hover too."""
    admittance_params: dict[str, Any]
    """Admittance gains (for ``admittance_frame = "world_xz"``; ``frame`` is set from it):
    ``axes`` [x, z], ``stiffness`` N/m, ``damping`` N·s/m,
    ``ft_time_constant`` s, ``max_speed`` m/s, ``force_feedforward``, ``force_deadband`` N."""
    impedance_gains: list[float]
    """Joint-impedance stiffness and damping (diagonal), N·m/rad and N·m·s/rad."""
    integration_margin: float
    """The flight integrators start once the CoG is this far above its height on the ground, m."""
    admittance_frame: str
    """``"world_xz"`` (the paper's x and z) or ``"pivot_polar"`` (radial, tangential)."""
    polar_stiffness: list[float]
    """Spring K of the polar admittance (radial, tangential), N/m."""
    polar_damping: list[float]
    """Damping D of the polar admittance (radial, tangential), N·s/m."""
    estimation: bool
    """Estimate the pivot and the box's moment online and re-plan on them."""
    estimator: dict[str, Any]
    """The pivot estimator's settings (``prior_sigma`` m, ``noise`` m, ``spacing`` m,
    ``min_arc_deg``, ``max_sigma`` m, ``prior_gate``, ``outlier_sigma``,
    ``moment_prior_fraction``, ``moment_noise`` N·m, ``moment_interval`` s, ``moment_gate``
    N·m: a moment sample whose innovation exceeds it plus ``outlier_sigma`` standard deviations
    of the prediction is not learnt, its moment is added to the pivot's force target instead,
    ``lateral_force`` N, ``min_moment_snr``: the estimates of a box whose believed m g a is
    below this many ``moment_noise`` are never used)."""
    replan_distance: float
    """Re-plan when the estimated pivot or radius moved this far from the plan's, m."""
    replan_moment_fraction: float
    """Re-plan when the estimated moment differs by this fraction from the plan's."""
    lateral_hold: bool
    """Hold the grasp stiffly across the pivot plane once a lateral load on it is found."""
    shed_angle_deg: float
    """A rotor lost (or a robot that cannot hold its altitude) with the box standing at least
    this far up lets go of it at once and lands alone, deg (90: never)."""

@final
class InteractionParams(_Params):
    """Interaction-control parameters; either part may be None (off)."""

    impedance: dict[str, Any] | None
    """Joint impedance: ``stiffness`` and ``damping`` (n-1)x(n-1) matrices, N·m/rad, N·m·s/rad."""
    admittance: dict[str, Any] | None
    """Task-space admittance (fields as ``MissionParams.admittance_params``)."""

@final
class ApproachParams(_Params):
    """Settings of the grasp from flight (docs/physics.md §14): the approach path, the
    closing and the verification."""

    opening: float
    """Gap between each sphere and its box face in the open shape, m."""
    margin: float
    """Smallest distance any part but the spheres keeps from the box along the path, m (beams taken
    ``beam_radius`` thick, guards ``rotor_guard_radius``)."""
    transit_height: float
    """Height of the robot's lowest point above the box top while it reshapes and transits, m."""
    speed: float
    """Peak speed of the rise and the transit, m/s."""
    descent_speed: float
    """Peak speed of the descent, m/s."""
    yaw_rate: float
    """Yaw rate of the reshaping, at most, rad/s."""
    tilt_limit: float
    """Tilt the path's accelerations may need, at most, rad."""
    beam_radius: float
    """Radius of the link beams and arms for the clearance, m."""
    push_depth: float
    """How far below the standing height the descent's reference ends, m."""
    descent_tolerance: float
    """The descent begins once the CoG estimate has stayed this close to the landing spot
    horizontally, m; low over the box, a drift beyond ``margin`` fails the attempt."""
    standing_tolerance: float
    """A touch-down this far above the standing height is on something else: the attempt is
    repeated, m."""
    touch_error: float
    """Touch-down: the CoG estimate this far above the descending reference, m ..."""
    touch_speed: float
    """... with a vertical speed below this, m/s ..."""
    touch_window: float
    """... for this long, s."""
    thrust_ramp: float
    """Time the thrust takes to go from hover to ``closing_lift`` after the touch-down, and
    from it to idle once both spheres touch, s."""
    closing_lift: float
    """Fraction of the hover thrust the rotors keep while the joints close (the legs slide)."""
    contact_force: float
    """Contact: an FT force magnitude above this, N."""
    close_time: float
    """Time the closing takes from the open shape to the closed limit, s."""
    squeeze_time: float
    """Time the squeeze rises to the plan's once both spheres touch, s."""
    verify_time: float
    """Time the squeeze must hold for the grasp to verify, s."""
    squeeze_tolerance: float
    """Largest relative error of the squeeze (mean normal force) against the plan's."""
    slip_limit: float
    """Largest drift of either sphere during the verification, m."""
    normal_limit_deg: float
    """Largest angle by which a contact force may leave the friction cone about its face normal,
    deg."""
    max_attempts: int
    """Attempts at closing the grasp before the mission aborts."""
    retry_lift: float
    """Height above the standing CoG a retry lifts to before it descends again, m."""
    xy_pid: list[float]
    """The flight controller's x/y PID gains while flying the approach ``[k_p, k_i, k_d]``,
    1/s², 1/s³, 1/s; the mission's own return at the touch-down."""

@final
class PivotPlan:
    """The sequential force plan from :func:`plan_pivot`, one row per box angle (frozen).

    :class:`hydrus_pivot.PivotPlan` wraps it with its inputs; :meth:`Sim.run_mission` takes
    it as is. Built directly from arrays (e.g. read back from a file), it is checked: equal
    lengths, finite values, strictly increasing angles.
    """

    def __new__(
        cls,
        angle: ArrayLike,
        grasp_force: ArrayLike,
        ground_force: ArrayLike,
        friction_residual: ArrayLike,
        cone_margin: ArrayLike,
        grasp_point: ArrayLike,
        box_com: ArrayLike,
        squeeze_force: ArrayLike,
        iterations: list[int],
        status: list[str],
        solve_time: ArrayLike,
    ) -> Self: ...
    def __eq__(self, value: object, /) -> bool: ...
    def __len__(self) -> int: ...
    @property
    def angle(self) -> FloatArray:
        """Box angle θ, rad, shape (N,)."""
    @property
    def grasp_force(self) -> FloatArray:
        """Total grasp force f_R on the box (x, z), N, shape (N, 2)."""
    @property
    def ground_force(self) -> FloatArray:
        """Ground force f_e on the box (x, z), N, shape (N, 2)."""
    @property
    def friction_residual(self) -> FloatArray:
        """Friction residual ε, N, shape (N,)."""
    @property
    def cone_margin(self) -> FloatArray:
        """Both friction-cone margins, N, shape (N, 2)."""
    @property
    def grasp_point(self) -> FloatArray:
        """Grasp point p_R(θ), world x-z with the pivot edge at the origin, m, shape (N, 2)."""
    @property
    def box_com(self) -> FloatArray:
        """Box centre of mass p_g(θ), world x-z, m, shape (N, 2)."""
    @property
    def squeeze_force(self) -> FloatArray:
        """Squeeze per end effector, N, shape (N,)."""
    @property
    def iterations(self) -> npt.NDArray[np.int64]:
        """Interior-point iterations per step, shape (N,)."""
    @property
    def status(self) -> list[str]:
        """How each step was solved: ``Solved``, ``AlmostSolved``, ``Polished`` or ``Exact``."""
    @property
    def solve_time(self) -> FloatArray:
        """Solver time per step, s, shape (N,)."""

@final
class Sim:
    """The simulated world: ground, optional box, and the robot (rapier3d-f64, 1 kHz).

    The ``run_*`` methods run in Rust on a worker thread with the GIL released. Every 100 ms
    the calling thread checks for signals (Ctrl-C stops the run: ``KeyboardInterrupt``, the
    world left where the run stopped, no trajectory returned) and calls ``progress(done,
    total)`` (physics steps) if given (see :mod:`hydrus_pivot.progress`).

    Args:
        robot: Robot parameters, or a dict of changes to the default (None: the default quad).
        box_params: The box; None for a world without one. It lies flat with its pivot edge at
            the origin unless ``box_pose`` is given.
        sim: Simulation parameters (default ``SimParams()``).
        q0: Initial joint angles, rad, shape (n-1,) (default 2π/n each).
        robot_pose: Root (link 1) frame pose: (3,) position, m, or (7,) position and
            quaternion ``[x, y, z, w]`` (default: standing on its legs at the origin).
        box_pose: Box centre pose, (3,) or (7,) like ``robot_pose``.

    Raises:
        InvalidParamsError: For bad parameters or shapes, or bodies overlapping at the start.
    """

    def __new__(
        cls,
        robot: RobotParams | dict[str, Any] | None = None,
        box_params: BoxParams | None = None,
        sim: SimParams | dict[str, Any] | None = None,
        q0: ArrayLike | None = None,
        robot_pose: ArrayLike | None = None,
        box_pose: ArrayLike | None = None,
    ) -> Self: ...
    @property
    def time(self) -> float:
        """Simulated time, s."""
    @property
    def steps(self) -> int:
        """Physics steps taken."""
    def run_open_loop(
        self,
        thrust_cmd: ArrayLike,
        joint_target: ArrayLike,
        record_every: int = 1,
        progress: Callable[[int, int], object] | None = None,
    ) -> dict[str, FloatArray]:
        """Runs one physics step per row of commands, entirely in Rust (releases the GIL).

        Args:
            thrust_cmd: Rotor thrust commands, N, shape (T, n). A non-positive command disarms
                the rotor (its thrust decays to 0); positive ones saturate to the limits.
            joint_target: Joint targets of the servo PD, rad, (T, n-1) or (n-1,) for all steps.
            record_every: Record a sample after every k-th step (T' = T // k samples, the first
                at time k·dt).

        Returns:
            The trajectory: arrays shaped (T', *shape), e.g. ``time`` (T',), ``link_position``
            (T', n, 3), ``joint_angle`` (T', n-1), ``thrust`` (T', n), ``ee_force`` (T', 2, 3),
            ``ft_head`` (T', 6), ``box_angle`` (T',). World frame, SI units, quaternions
            ``[x, y, z, w]``; see the ``hydrus_sim::Trajectory`` docs for every column.

        Raises:
            InvalidParamsError: For a wrong shape or a non-finite command (nothing is run).
        """
    def run_flight(
        self,
        duration: float,
        reference: list[dict[str, Any]],
        flight: FlightParams | dict[str, Any] | None = None,
        events: list[dict[str, Any]] | None = None,
        record_every: int = 10,
        interaction: InteractionParams | dict[str, Any] | None = None,
        progress: Callable[[int, int], object] | None = None,
    ) -> dict[str, FloatArray]:
        """Flies the robot with the flight controller for ``duration`` s (releases the GIL).

        The controller reads only the simulated sensors. Physics and attitude loop at 1 kHz,
        position loop at the motion-capture rate, LQI gains redesigned at ``gain_rate``.

        Args:
            duration: Simulated time, s.
            reference: Keyframes ``{"time": s, "position": [x, y, z] (CoG, world, m),
                "yaw": rad (CoG frame), "joints": [rad] * (n-1), "ee_force": [[N] * 3] * 2}``
                with increasing times; position, yaw and joints interpolate linearly, the
                planned end-effector forces (world, on the robot) hold until the next keyframe.
            flight: Controller parameters (default ``FlightParams()``).
            events: ``{"time": s, "kind": "attach_payload", "mass": kg, "radius": m}`` (a bar
                appears between the end effectors, fixed to both) or
                ``{"time": s, "kind": "release_payload"}``.
            record_every: Record every k-th physics step.
            interaction: Interaction control around the flight controller (Sec. VI):
                ``{"impedance": {"stiffness": K (n-1)x(n-1) N·m/rad, "damping": D N·m·s/rad}
                or None, "admittance": {"axes": [x, z], "stiffness": [K_x, K_z] N/m,
                "damping": [D_x, D_z] N·s/m, "ft_time_constant": s, "max_speed": m/s,
                "force_feedforward": bool, "force_deadband": N} or None}``. The impedance
                squeezes with the keyframes' ``squeeze`` (N per end effector); the admittance
                follows ``D ṗ_ref = K (p_d − p̂) − (f_d − f̂)`` with f_d the keyframes'
                ``ee_force`` sum and f̂ the filtered FT readings (forces on the robot, world).
                Events ``attach_payload`` also take ``"weld": False`` for a bar held by friction.

        Returns:
            The trajectory (as :meth:`run_open_loop`) plus ``ctrl_*`` controller signals
            (targets, estimates, integrators, ``ctrl_gain_update``) and ``gain_updates`` (the
            times the gains were redesigned, s).

        Raises:
            InvalidParamsError: For a bad reference, event or duration (nothing is run).
            InfeasibleError: If the initial shape cannot hover.
        """
    def run_mission(
        self,
        max_duration: float,
        plan: PivotPlan,
        q_grasp: ArrayLike,
        mission: MissionParams | dict[str, Any] | None = None,
        flight: FlightParams | dict[str, Any] | None = None,
        record_every: int = 10,
        box_model: BoxParams | None = None,
        progress: Callable[[int, int], object] | None = None,
        believed_pivot_offset: float = 0.0,
        squeeze_safety: float | None = None,
        approach: ApproachParams | dict[str, Any] | None = None,
        end: str = "far",
        then_pivot: bool = False,
        box_offset: ArrayLike | None = None,
        then_regrasp: bool = False,
        tumble: TumbleParams | dict[str, Any] | None = None,
        tumbles: int = 1,
        stand_up: bool = False,
        regrasp: ApproachParams | dict[str, Any] | None = None,
    ) -> dict[str, Any]:
        """Flies the pivot mission (``hydrus_core::control::mission``) until it is done or
        aborted, or for ``max_duration`` s; releases the GIL.

        Args:
            max_duration: Simulated time limit, s.
            plan: The force plan (``hydrus_pivot.PivotPlan.core``).
            q_grasp: The grasp shape, rad; the world must start with the robot grasping the
                box lying flat (see ``geometry.grasp_placement``).
            mission: Mission parameters, or a dict of overrides of the defaults.
            flight: Flight parameters (default ``FlightParams.contact()``).
            record_every: Record every k-th physics step.
            box_model: The box the controller believes (default: the world's box). It knows
                where it grasps; the pivot edge it assumes lies ``length − grasp_from_end``
                along the box and ``height / 2`` below the grasp point, so a wrong length or
                height is a wrong pivot (the paper's grasp-point offset). ``plan`` should be
                planned for the same box.
            progress: ``progress(done, total)`` callback over the physics steps.
            believed_pivot_offset: How far the pivot edge the controller believes lies from the
                true one along the box axis, m (0.03: the box lies 3 cm from where the robot
                believes it); within ±1 m.
            squeeze_safety: The plan's squeeze safety factor, for re-planning on the estimate
                (``MissionParams.estimation``); default the planner's 1.5.
            approach: With it the robot starts away from the box (hovering or standing) and
                grasps it from flight first (phases ``approach``, ``descend``, ``close``,
                ``verify``; docs/physics.md §14); None: it starts grasped.
            end: The box end the grasp from flight takes, ``"far"`` or ``"near"``.
            then_pivot: After the grasp from flight verified, pivot (the far end of a box along
                world x only); else hold the grasp standing.
            box_offset: Where the robot believes the box lies minus where it lies, (x, y), m.
            then_regrasp: After the pivot's release and retreat, grasp the upright box again
                from flight at the end now on the ground (needs ``then_pivot``).
            tumble: With it the mission tumbles the box end over end instead of standing it up
                (docs/physics.md §16): the plan is :func:`plan_tumble`'s for the believed box
                (the estimation is off), phases ``pivot`` (through the switch at 90°) and
                ``lower``, then ``release`` and ``retreat``, and the grasp from flight of the
                laid box's far end before each next tumble.
            tumbles: How many tumbles (0 ..= 20; 0 only with ``stand_up``).
            stand_up: After the last tumble, grasp the far end again and pivot the box upright.
            regrasp: The grasp from flight's settings between tumbles (``ApproachParams``).

        Returns:
            The trajectory with the controller signals (``ctrl_phase``, ``ctrl_theta_est``,
            ``ctrl_f_plan_x`` …), ``phase_times`` (dict), ``abort_reason`` (str or None),
            ``final_phase``, ``gain_updates``, ``replans`` (int: force plans re-solved on the
            estimate), ``estimated_box`` (the box of the final plan with estimation, else None),
            ``detections`` (``(kind, time s)`` of each episode the fault monitor detected),
            ``weak_rotor`` (``(rotor, estimated efficiency, time s)`` of the weak rotor it isolated,
            or None) and ``degraded`` (``(rotor, believed efficiency, time s)`` of the weak rotor
            the mission flew on around, efficiency 0 for a rotor taken as lost, or None). With
            estimation the signals ``ctrl_est_pivot_x`` … carry the estimator's state (NaN
            without). With ``approach`` also ``approach``: ``plan`` (as :func:`plan_approach`
            returns it), ``attempts``, ``closed_at``, ``touchdown_at`` (s or None), ``check``
            (``squeeze_error``, ``normal_angle_deg``, ``slip_m``, ``skew_m``: how far the head
            sphere's centre lies along the box from the tail's, m) and ``failures`` (time,
            reason) of each failed attempt; ``chained`` (a list of the same for the grasps after
            the pivot) and ``chain_error`` (why the chained grasp could not be planned, or None).
            ``transitions``: every (time s, phase entered). With ``tumble`` also ``tumble``
            (``tumbles``, ``stand_up``, ``stood_up`` s or None, ``top_angle`` and
            ``release_angle`` rad, ``releases`` (time s, θ̂ rad, e₀'s x m) and ``switches``
            (start, end of each dwell at 90°, s)) and ``regrasps`` (each grasp from flight
            between tumbles as ``approach`` above).
        """
    def add_faults(self, faults: list[dict[str, Any]]) -> None:
        """Injects faults into the robot from the next step on (docs/physics.md §15).

        Args:
            faults: Each a dict of ``kind`` (``rotor``, ``rotor_stuck``, ``motor_lag``,
                ``mocap_dropout``, ``mocap_latency``, ``mocap_outlier``, ``ft_bias``,
                ``ft_drift``, ``ft_spike``, ``ft_saturation``, ``ft_dropout``, ``gyro_bias``,
                ``encoder_bias``, ``servo_stall``, ``servo_compliance``, ``command_latency``,
                ``wind``, ``slippery_floor``: robot 0's is the floor's),
                ``start`` (s), an optional ``duration`` (s; default to the end) and the kind's
                settings (e.g. ``rotor`` and ``efficiency`` in [0, 1]).

        Raises:
            InvalidParamsError: For an unknown kind or setting, a missing, non-finite or
                out-of-range value (naming ``faults[i].key``); then none of them is added.
        """
    def set_rotor_state(self, thrust: ArrayLike) -> None:
        """Sets the rotors' lagged thrust (N, shape (n,)), e.g. to start spun up at hover."""
    def add_disturbance(
        self,
        body: str | int,
        force: ArrayLike,
        torque: ArrayLike | None = None,
        point: ArrayLike | None = None,
        start: float = 0.0,
        end: float = ...,
    ) -> None:
        """A scripted external wrench on ``"box"`` or link ``i`` (0-based) in [start, end) s.

        Args:
            body: ``"box"`` or a link index.
            force: World force, N, (3,).
            torque: Additional world torque, N·m, (3,).
            point: Application point in the body frame, m (default: the centre of mass).
            start: Start time, s.
            end: End time, s (exclusive; default never).
        """
    def state(self) -> dict[str, FloatArray]:
        """A snapshot of the current state with the trajectory's keys (no time axis)."""
    def hold_box(
        self,
        angle: float,
        radial_force: float,
        gains: ArrayLike,
        steps: int,
        initial_tangential: float = 0.0,
        record_every: int = 1,
        progress: Callable[[int, int], object] | None = None,
    ) -> dict[str, FloatArray]:
        """Holds the box on its pivot edge at ``angle`` by a force at its grasp point, in Rust
        (releases the GIL); the robot's rotors are off and its joints hold their angles.

        The force has a fixed radial part along the line from the pivot edge to the grasp
        point and a tangential part (perpendicular, positive lifting) from a PID on the angle
        error, updated every physics step (``hydrus_sim::probe``).

        Args:
            angle: Box angle to hold, rad, in [0, π).
            radial_force: Radial part, N (positive away from the edge).
            gains: PID gains (proportional N/rad, integral N/(rad·s), derivative N·s/rad).
            steps: Physics steps.
            initial_tangential: Tangential part at the start, N (the integrator's start).
            record_every: Record every k-th step.

        Returns:
            The trajectory (as :meth:`run_open_loop`) plus ``ctrl_hold_radial``,
            ``ctrl_hold_tangential``, ``ctrl_hold_force_x``, ``ctrl_hold_force_z`` (N) and
            ``ctrl_hold_angle_error`` (rad).

        Raises:
            InvalidParamsError: For a world without a box or a bad value (nothing is run).
        """
    def mass_properties(self, body: str | int) -> dict[str, Any]:
        """The mass properties the engine holds for ``"box"``, ``"payload"`` or link ``i``:
        ``mass`` kg, ``com`` (3,) m in the body frame, ``inertia`` (3, 3) kg·m² about the com in
        body axes.

        Raises:
            InvalidParamsError: For a body the world does not have.
        """
    def colliders(self) -> list[dict[str, Any]]:
        """Every collider as the engine holds it: the ground, the box, the robot's parts (in
        insertion order) and the end-effector spheres.

        Each is a dict: ``body`` (``"ground"``, ``"box"`` or a link index), ``end_effector``
        (bool), ``shape`` (``"ball"`` with ``radius``; ``"capsule"`` with ``segment`` (2, 3)
        and ``radius``; ``"cylinder"`` along its y axis with ``half_height`` and ``radius``;
        ``"cuboid"`` with ``half_extents`` (3,)), ``position`` (3,) and ``quaternion``
        ``[x, y, z, w]`` in the body frame (the world for the ground), m, and ``friction`` (its
        own coefficient; a pair's is the product).
        """

@final
class PivotStepper:
    """The pivot mission as a steppable environment (the Rust half of ``HydrusPivot-v0``).

    Holds a world built as :class:`Sim` builds it (the robot at its grasp ``q_grasp``, posed by
    ``robot_pose``) and the mission controller ``Sim.run_mission`` flies; :meth:`step` runs
    ``substeps`` physics steps in one call with the GIL released. With no residual the state
    after call ``k`` is the state ``run_mission`` records at step ``k · substeps`` with
    ``record_every=substeps``, bit for bit.

    Args:
        robot: Robot parameters, or a dict of changes to the default.
        box_params: The true box (flat, pivot edge at the origin).
        plan: The force plan (of the believed box).
        q_grasp: Joint angles of the grasp, rad, (n-1,).
        sim: Simulation parameters.
        robot_pose: Root frame pose at the grasp, (3,) or (7,) as for :class:`Sim`.
        mission: Mission parameters or a dict of overrides.
        flight: Flight parameters (default ``FlightParams.contact()``).
        box_model: The box the controller believes (default the true box).
        believed_pivot_offset: As for :meth:`Sim.run_mission`, m.
        squeeze_safety: As for :meth:`Sim.run_mission` (the plan's squeeze safety factor, for
            re-planning on the estimate).
        substeps: Physics steps per :meth:`step` (>= 1).
        record: Record the state after every :meth:`step` (see :meth:`recording`).

    Raises:
        InvalidParamsError: For bad parameters or shapes (nothing is built).
    """

    def __new__(
        cls,
        robot: RobotParams | dict[str, Any],
        box_params: BoxParams,
        plan: PivotPlan,
        q_grasp: ArrayLike,
        sim: SimParams | dict[str, Any] | None = None,
        robot_pose: ArrayLike | None = None,
        mission: MissionParams | dict[str, Any] | None = None,
        flight: FlightParams | dict[str, Any] | None = None,
        box_model: BoxParams | None = None,
        believed_pivot_offset: float = 0.0,
        squeeze_safety: float | None = None,
        substeps: int = 10,
        record: bool = False,
    ) -> Self: ...
    @staticmethod
    def observation_layout(n_links: int) -> list[tuple[str, int]]:
        """The observation's entries (name, width) in order: the robot's own estimates.

        ``time`` (s); ``mocap_position`` (m), ``mocap_quaternion`` (``[x, y, z, w]``),
        ``mocap_velocity`` (m/s, world), ``mocap_angular_velocity`` (rad/s, baselink) of the
        latest motion-capture sample; ``imu_gyro`` (rad/s), ``imu_accel`` (m/s²);
        ``joint_angle`` (encoders, rad); ``ft_head``, ``ft_tail`` (filtered FT forces, sensor
        frame, N); ``force_estimate`` (the admittance's contact force on the robot, world, N);
        ``theta_est``, ``theta_cmd`` (rad); ``plan_force`` (the plan's f_R at θ̂, world x and z,
        N), ``plan_point`` (p_R at θ̂, m), ``plan_squeeze`` (N); ``phase`` (one-hot over
        :data:`PHASES`).
        """
    @staticmethod
    def truth_layout(n_links: int) -> list[tuple[str, int]]:
        """The true state's entries (name, width) in order.

        ``box_angle`` (rad), ``box_angular_velocity`` (rad/s), ``box_position`` (m),
        ``pivot_edge`` (the pivot edge's centre, world, m), ``robot_com`` (m), ``tilt`` (the
        baselink's tilt, rad), ``ground_force`` (ground on box, N), ``cone_margin`` (μ f_n − |f_t|
        of it, N), ``ee_force`` (on the two spheres, N, 2 × 3), ``thrust`` (N, n),
        ``plan_force_error`` (|f̂ − f_d| against the plan at θ̂, N), ``force_error`` (the
        mission's logged error, NaN outside the pivot), ``phase``, ``abort_reason`` (numbers).
        """
    def add_faults(self, faults: list[dict[str, Any]]) -> None:
        """Injects faults into the episode's robot (as :meth:`Sim.add_faults`)."""
    def add_disturbance(
        self,
        body: str | int,
        force: ArrayLike,
        torque: ArrayLike | None = None,
        point: ArrayLike | None = None,
        start: float = 0.0,
        end: float = ...,
    ) -> None:
        """A scripted external wrench, as :meth:`Sim.add_disturbance`."""
    def step(
        self, residual: ArrayLike | None = None, setpoint: ArrayLike | None = None
    ) -> tuple[FloatArray, FloatArray, int]:
        """Runs up to ``substeps`` physics steps (fewer once the mission is finished; none
        after it), GIL released.

        Args:
            residual: ``[dx, dz, dfx, dfz]``: offsets of the CoG set point in world x and z, m,
                and of the planned force on the box in world x and z, N, while the robot carries
                the box (take-off, hover, pivot). None: zero.
            setpoint: ``[x, y, z, yaw, q_1 … q_{n-1}]`` replacing the set point's CoG position
                (m), yaw (rad) and joint targets (rad) in those phases. None: the mission's.

        Returns:
            (observation, truth, physics steps run), laid out by :meth:`observation_layout` and
            :meth:`truth_layout`.

        Raises:
            InvalidParamsError: For a wrong shape or a non-finite value (nothing is run).
        """
    def observe(self) -> tuple[FloatArray, FloatArray]:
        """The current (observation, truth), as :meth:`step` returns them."""
    def recording(self) -> dict[str, Any] | None:
        """The states recorded since the last call (the trajectory keys of
        ``Sim.run_mission``, with ``phase_times``, ``abort_reason`` and ``final_phase``), or
        None when not recording."""
    def scene(self) -> dict[str, Any]:
        """The scene now, world frame: ``time`` s, ``link_position`` (n lists of 3), m, and
        ``link_quaternion`` (n lists [x, y, z, w]) of each link frame, ``box_position`` m and
        ``box_quaternion`` of the box centre, ``box_angle`` rad (None without a box); the
        columns :func:`hydrus_pivot.plots.scene_segments` reads, one sample."""
    @property
    def finished(self) -> bool:
        """Whether the mission is over (done or aborted, after its final hover)."""
    @property
    def time(self) -> float:
        """Simulated time, s."""
    @property
    def substeps(self) -> int:
        """Physics steps per :meth:`step`."""
    @property
    def phase(self) -> str:
        """The mission's current phase (one of :data:`PHASES`)."""
    @property
    def abort_reason(self) -> str | None:
        """Why the mission aborted, if it did."""

def fly_cooperative(
    robot: RobotParams,
    box_params: BoxParams,
    grasps: list[dict[str, Any]],
    mode: str = "ground",
    height: float = 0.5,
    sim: SimParams | None = None,
    mission: MissionParams | dict[str, Any] | None = None,
    flight: FlightParams | dict[str, Any] | None = None,
    squeeze_safety: float = 3.0,
    max_duration: float = 90.0,
    record_every: int = 10,
    disturbances: list[dict[str, Any]] | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> dict[str, Any]:
    """Flies a cooperative mission (``hydrus_sim::coop``, docs/physics.md §13): one robot of
    ``robot``'s kind per grasp, each with its own mission controller on its own sensors, sharing
    the k-contact plan and the phase clock; robots collide with each other, the box and the
    ground; releases the GIL.

    Args:
        robot: The robots' parameters.
        box_params: The box.
        grasps: One dict per robot. Mode ``"ground"``: ``{"point": (a, b), "side": "+x" |
            "-x", "q": (n − 1,)}``: the sphere midpoint in box coordinates (a along the box from
            its pivot edge, b up from its bottom face, m; the spheres on the side faces), the
            side of the grasp the robot's body is on, the grasp's joint angles (rad). A robot
            whose feet end up above the ground starts in the air, rotors at hover thrust.
            Mode ``"air"``: two dicts with only ``"q"``: robot A's (it holds the box
            ``grasp_from_end`` from its pivot end, body beyond that end, as the pivot) and robot
            B's (as far from the far end, body beyond it; it turns the box).
        mode: ``"ground"`` (the box flat with its pivot edge at the origin) or ``"air"`` (the
            box flat with its bottom ``height`` m up, held in place until the end of the
            ground phase, both robots in the air; every robot holds the box at the end).
        height: Air mode: the box bottom's start height, m (> 0).
        sim: Simulation parameters (robot r's sensor noise is seeded by ``robot_seed``).
        mission: Mission parameters, or a dict of overrides of the defaults. With
            ``estimation`` (the default) each turning robot runs its own pivot estimator on its
            own sensors (signals ``ctrl_est_*``) without re-planning.
        flight: Flight parameters (default ``FlightParams.contact()``).
        squeeze_safety: The plan's squeeze safety factor.
        max_duration: Simulated time limit, s.
        record_every: Record every k-th physics step.
        disturbances: ``{"robot": r, "body": ..., "force": ..., "torque": ..., "point": ...,
            "start": ..., "end": ...}`` each: a disturbance (as ``Sim.add_disturbance``) on robot
            r's link or on the box.
        progress: ``progress(done, total)`` callback over the physics steps.

    Returns:
        ``robots``: per robot the trajectory with its controller signals, ``phase_times``,
        ``abort_reason``, ``final_phase``, ``gain_updates`` and ``replans`` (as
        ``Sim.run_mission``); ``plan``: the k-contact plan's ``angle`` (N,), ``grasp_force``
        and ``grasp_point`` (N, k, 2) for the k turning robots, ``pivot_force`` (N, 2),
        ``pivot_squeeze`` (N,), ``squeeze_force`` and ``utilisation`` (N, k), ...;
        ``grasp_box`` (robots, 2): each robot's grasp point, box coordinates, m;
        ``pivot_box`` (2,): the plan's pivot, box coordinates, m; ``roles``: ``"grasp <c>"``
        (follows plan column c) or ``"pivot"``; ``airborne``: each robot's start in the air;
        ``sides``; ``q_grasp``: each robot's grasp, rad; ``robot_contact``: ``steps`` with a
        robot–robot contact and the largest such force ``max_force_n``, N.

    Raises:
        InvalidParamsError: For bad inputs, naming the field (e.g. ``grasps[1].point[0]``), or
            robots that overlap each other or the box at the start.
        InfeasibleError: When no k-contact plan exists (the box too heavy for the robots).
    """

def step_batch(
    steppers: list[PivotStepper],
    residuals: ArrayLike | None = None,
    setpoints: ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Steps every stepper once in one call, in parallel over the worlds (GIL released); each
    as its own :meth:`PivotStepper.step` would.

    Args:
        steppers: The worlds (each at most once).
        residuals: (N, 4) residuals, or None.
        setpoints: (N, 4 + n - 1) set points, or None.

    Returns:
        (observations (N, ·), truths (N, ·), physics steps run (N,)).

    Raises:
        InvalidParamsError: For wrong shapes, non-finite values or a stepper listed twice.
    """

def solve_care(
    a: ArrayLike, b: ArrayLike, q: ArrayLike, r: ArrayLike, warm_start: ArrayLike | None = None
) -> dict[str, Any]:
    """Solves AᵀP + PA − PBR⁻¹BᵀP + Q = 0 for the stabilising P and K = R⁻¹BᵀP.

    Newton–Kleinman warm-started from ``warm_start`` (a gain K, m×n) when it stabilises, else
    the matrix-sign method on the Hamiltonian; every answer is verified (residual ≤ 1e-9,
    closed loop Hurwitz). Releases the GIL.

    Returns:
        ``p`` (n, n), ``k`` (m, n), ``residual`` (relative), ``iterations``, ``method``.

    Raises:
        InvalidParamsError: For inconsistent shapes.
        InfeasibleError: When (A, B) is not stabilisable or no verified solution exists.
    """

def lqi_design(
    model: RobotModel, q: ArrayLike, weights: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The LQI design of the flight controller at joint angles ``q``.

    Returns:
        ``a`` (12, 12), ``b`` (12, n), ``q`` (12, 12), ``r`` (n, n), ``k`` (n, 12), ``p``,
        ``residual``, ``abscissa`` (largest closed-loop real part, 1/s).

    Raises:
        InfeasibleError: If the shape is not stabilisable (e.g. a singular allocation).
    """

def time_care(
    a: ArrayLike,
    b: ArrayLike,
    q: ArrayLike,
    r: ArrayLike,
    warm_start: ArrayLike | None = None,
    repeats: int = 200,
) -> float:
    """Median time of ``repeats`` :func:`solve_care` calls measured inside Rust, s."""
