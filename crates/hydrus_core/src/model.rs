//! The configuration-dependent rigid-body model of a planar multilink aerial robot
//! (`docs/physics.md`): kinematics, mass properties, allocation, hover thrust (3), feasibility,
//! control authority, the lab's fc metrics, end-effector Jacobians and joint statics (5), and
//! the batch evaluator of all that over a joint grid ([`grid`]).
//!
//! Frames: positions of parts (link origins, CoG, end effectors) are given in the root frame,
//! which is link 1's frame; dynamic quantities (inertia, rotor positions, allocation, external
//! wrench) are in the CoG frame C (origin at the CoG, axes of the baselink).

use nalgebra::{Matrix3, Matrix4, Vector2, Vector3, Vector4};
use std::fmt;

use crate::error::{HydrusError, Result};
use crate::params::{Params, RobotParams};

mod authority;
mod fastmath;
pub mod grid;
mod statics;

pub use grid::{GRID_REASONS, GridEvaluation, GridOutput, reason_code};
pub use statics::JointStatics;

/// Relative singular-value threshold below which the allocation is reported singular.
pub const SINGULAR_RATIO: f64 = 1e-7;

/// Slack on the joint limits, rad: half a count of the servo encoder (2π/8192), so that the
/// lab's nominal q = π/2 typed as 1.5708 (or 1.571) is not rejected for being 4e-6 rad beyond it.
pub const JOINT_LIMIT_TOLERANCE: f64 = 3.8e-4;

/// A part of the robot named in a self-collision (`Copy`: no heap allocation per configuration).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// The rotor guard of link `i` (0-based; displayed 1-based as `rotor guard {i + 1}`).
    RotorGuard(usize),
    /// The end-effector sphere on the head link (link 1).
    HeadEndEffector,
    /// The end-effector sphere on the tail link (link n).
    TailEndEffector,
}

impl fmt::Display for Part {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::RotorGuard(i) => write!(f, "rotor guard {}", i + 1),
            Self::HeadEndEffector => write!(f, "head end effector"),
            Self::TailEndEffector => write!(f, "tail end effector"),
        }
    }
}

/// Why a configuration cannot hover (the first reason found, checked in this order).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Infeasibility {
    /// Joint `joint` (0-based) at `value` rad is outside the joint limits.
    JointLimit {
        /// 0-based joint index.
        joint: usize,
        /// Joint angle, rad.
        value: f64,
    },
    /// Two parts overlap (rotor guards, end-effector spheres).
    SelfCollision {
        /// First part, e.g. `rotor guard 1` (1-based link numbers when displayed).
        a: Part,
        /// Second part.
        b: Part,
    },
    /// The allocation matrix Q has (numerically) lost rank: rotors on a line.
    SingularAllocation,
    /// Hover thrust of rotor `rotor` (0-based) is outside `[thrust_min, thrust_max]`.
    ThrustOutOfLimits {
        /// 0-based rotor index.
        rotor: usize,
        /// Hover thrust, N.
        thrust: f64,
    },
}

impl Infeasibility {
    /// Short machine-friendly category: `joint limit`, `self-collision`, `singular allocation`,
    /// `thrust out of limits`.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::JointLimit { .. } => "joint limit",
            Self::SelfCollision { .. } => "self-collision",
            Self::SingularAllocation => "singular allocation",
            Self::ThrustOutOfLimits { .. } => "thrust out of limits",
        }
    }
}

impl fmt::Display for Infeasibility {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::JointLimit { joint, value } => {
                write!(f, "joint limit: joint {} at {value:.4} rad", joint + 1)
            }
            Self::SelfCollision { a, b } => write!(f, "self-collision: {a} / {b}"),
            Self::SingularAllocation => write!(f, "singular allocation"),
            Self::ThrustOutOfLimits { rotor, thrust } => {
                write!(f, "thrust out of limits: rotor {} at {thrust:.3} N", rotor + 1)
            }
        }
    }
}

/// One lumped body per link, in its link frame (end-effector mass already merged in).
#[derive(Debug, Clone)]
pub(crate) struct Body {
    pub(crate) mass: f64,
    pub(crate) com: Vector3<f64>,
    pub(crate) inertia: Matrix3<f64>,
}

/// Everything the model knows at one joint vector (and optional external wrench).
///
/// Reuse one value with [`RobotModel::evaluate_into`] to avoid heap allocation per
/// configuration; [`RobotModel::at`] allocates a fresh one.
#[derive(Debug, Clone, Default)]
pub struct Configuration {
    /// Joint angles, rad (n − 1).
    pub q: Vec<f64>,
    /// Link frame origins in the root frame, m (n).
    pub link_origins: Vec<Vector3<f64>>,
    /// Link frame yaw angles in the root frame, rad (n).
    pub link_yaws: Vec<f64>,
    /// Total mass M, kg.
    pub total_mass: f64,
    /// Centre of mass in the root frame, m.
    pub cog: Vector3<f64>,
    /// Yaw of the CoG frame C (the baselink's) in the root frame, rad.
    pub cog_yaw: f64,
    /// Inertia about the CoG in frame C, kg·m².
    pub inertia: Matrix3<f64>,
    /// Rotor thrust points relative to the CoG in frame C, m (n).
    pub rotor_positions: Vec<Vector3<f64>>,
    /// Rotor thrust points in the root frame, m (n).
    pub rotor_positions_root: Vec<Vector3<f64>>,
    /// Allocation Q (3): column i is `[p_y,i, -p_x,i, c_i, 1]` (roll, pitch, yaw torque, thrust).
    pub allocation: Vec<Vector4<f64>>,
    /// External force on the robot used for the hover thrust, frame C, N.
    pub external_force: Vector3<f64>,
    /// External torque about the CoG used for the hover thrust, frame C, N·m.
    pub external_torque: Vector3<f64>,
    /// Hover thrust (3) `F = Q⁻¹ [-τ_ext; M g - f_ext,z]` (minimum-norm for n > 4), N (n).
    pub hover_thrust: Vec<f64>,
    /// Population variance of the hover thrust, N².
    pub thrust_variance: f64,
    /// Control authority mt(q): largest symmetric roll, pitch, yaw torque about the hover, N·m.
    pub authority: [f64; 3],
    /// The lab's feasible-control-torque metric fc_t_min, N·m.
    pub fc_t_min: f64,
    /// The lab's roll/pitch metric fc_rp_min, N·m.
    pub fc_rp_min: f64,
    /// `None` when the configuration can hover; otherwise the first reason it cannot.
    pub infeasibility: Option<Infeasibility>,
    /// Sphere centres of the head and tail end effectors in the root frame, m.
    pub ee_positions: Option<[Vector3<f64>; 2]>,
    /// Planar (x, y) Jacobians of the two sphere centres with respect to
    /// `[x_root, y_root, yaw_root, q_1, …, q_{n-1}]`, row-major `2 × (n + 2)` each.
    pub ee_jacobians: Option<[Vec<f64>; 2]>,
    /// Static joint torques holding the shape in hover (rotor drag moments), N·m (n − 1).
    pub joint_torque: Vec<f64>,
}

impl Configuration {
    /// `true` when the configuration can hover.
    pub fn is_feasible(&self) -> bool {
        self.infeasibility.is_none()
    }

    /// Number of links.
    pub fn n_links(&self) -> usize {
        self.link_origins.len()
    }
}

/// Largest joint angle the model evaluates, rad (2π): a joint turns less than a full turn either
/// way (the limits of HYDRUS are ±π/2); beyond, angles are refused rather than summed into
/// overflow (a 1e300 rad joint used to stall the allocation's SVD).
pub const JOINT_ANGLE_LIMIT: f64 = std::f64::consts::TAU;

/// The robot model: parameters plus the per-link lumped bodies derived from them.
#[derive(Debug, Clone)]
pub struct RobotModel {
    params: RobotParams,
    bodies: Vec<Body>,
    /// Rotor drag coefficients `c_i = σ_i κ`, m.
    drag: Vec<f64>,
    /// Sphere centres in their link frames (head in link 1, tail in link n).
    ee_local: Option<[Vector3<f64>; 2]>,
}

/// The Cheeseman–Bennett ground-effect thrust factor `T_IGE / T_OGE = 1 / (1 − (R / 4h)²)` of
/// a rotor of radius `radius` (m) at height `height` (m) above the ground, the height clipped
/// below `min_height_ratio · radius` where the formula stops being meaningful (docs/physics.md
/// §6); 1.
pub fn ground_effect_factor(height: f64, radius: f64, min_height_ratio: f64) -> f64 {
    let h = height.max(min_height_ratio * radius);
    let x = radius / (4.0 * h);
    1.0 / (1.0 - x * x)
}

/// Rotation about z by `yaw` as a 3×3 matrix.
pub fn rot_z(yaw: f64) -> Matrix3<f64> {
    let (s, c) = yaw.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Inertia tensor from `[ixx, iyy, izz, ixy, ixz, iyz]`.
pub fn inertia_matrix(i: &[f64; 6]) -> Matrix3<f64> {
    Matrix3::new(i[0], i[3], i[4], i[3], i[1], i[5], i[4], i[5], i[2])
}

/// Parallel-axis term `m (|d|² E − d dᵀ)`.
fn parallel_axis(mass: f64, d: &Vector3<f64>) -> Matrix3<f64> {
    (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * mass
}

impl RobotModel {
    /// Builds the model; validates the parameters.
    pub fn new(params: RobotParams) -> Result<Self> {
        params.validate()?;
        let n = params.n_links();
        let mut bodies: Vec<Body> = params
            .links
            .iter()
            .map(|l| Body {
                mass: l.mass,
                com: Vector3::from(l.com),
                inertia: inertia_matrix(&l.inertia),
            })
            .collect();
        let ee_local = params.end_effector.as_ref().map(|ee| {
            let (s, c) = ee.arm_angle.sin_cos();
            let head = Vector3::new(-ee.arm_length * c, ee.arm_length * s, ee.height);
            let tail =
                Vector3::new(params.link_length + ee.arm_length * c, ee.arm_length * s, ee.height);
            [head, tail]
        });
        if let (Some(ee), Some(local)) = (&params.end_effector, &ee_local)
            && ee.mass > 0.0
        {
            let sphere = Matrix3::identity() * (0.4 * ee.mass * ee.sphere_radius.powi(2));
            for (body, p) in [(0, local[0]), (n - 1, local[1])] {
                bodies[body] =
                    merge(&bodies[body], &Body { mass: ee.mass, com: p, inertia: sphere });
            }
        }
        let drag = params.links.iter().map(|l| l.rotor_direction * params.m_f_rate).collect();
        Ok(Self { params, bodies, drag, ee_local })
    }

    /// The parameters this model was built from.
    pub fn params(&self) -> &RobotParams {
        &self.params
    }

    /// Number of links n.
    pub fn n_links(&self) -> usize {
        self.bodies.len()
    }

    /// Lumped mass of link `i` (0-based) including its end effector, kg.
    pub fn body_mass(&self, i: usize) -> f64 {
        self.bodies[i].mass
    }

    /// Lumped CoM of link `i` (0-based) in its link frame, m.
    pub fn body_com(&self, i: usize) -> Vector3<f64> {
        self.bodies[i].com
    }

    /// Lumped inertia of link `i` (0-based) about its CoM, link axes, kg·m².
    pub fn body_inertia(&self, i: usize) -> Matrix3<f64> {
        self.bodies[i].inertia
    }

    /// Rotor drag coefficient `c_i = σ_i κ` of rotor `i` (0-based), m.
    pub fn rotor_drag(&self, i: usize) -> f64 {
        self.drag[i]
    }

    /// Sphere centres of the head and tail end effectors in their own link frames, if fitted.
    pub fn ee_local(&self) -> Option<[Vector3<f64>; 2]> {
        self.ee_local
    }

    /// Checks the length and finiteness of a joint vector.
    pub fn check_q(&self, q: &[f64]) -> Result<()> {
        let nj = self.n_links() - 1;
        if q.len() != nj {
            return Err(HydrusError::invalid(
                "q",
                format!("{} values", q.len()),
                format!("expected {nj} joint angles"),
            ));
        }
        for (j, v) in q.iter().enumerate() {
            if !v.is_finite() {
                return Err(HydrusError::invalid(format!("q[{j}]"), v, "must be finite"));
            }
            if v.abs() > JOINT_ANGLE_LIMIT {
                return Err(HydrusError::invalid(
                    format!("q[{j}]"),
                    v,
                    format!("must be within ±{JOINT_ANGLE_LIMIT} rad (2π)"),
                ));
            }
        }
        Ok(())
    }

    /// Evaluates the model at `q` with an optional external wrench on the robot (force and
    /// torque about the CoG, frame C); allocates a fresh [`Configuration`].
    pub fn at(
        &self,
        q: &[f64],
        external_force: Vector3<f64>,
        external_torque: Vector3<f64>,
    ) -> Result<Configuration> {
        let mut c = Configuration::default();
        self.evaluate_into(q, external_force, external_torque, &mut c)?;
        Ok(c)
    }

    /// Like [`RobotModel::at`] but writes into `out`, reusing its buffers (no heap allocation
    /// once `out` has held a configuration of this robot with at most 8 links).
    pub fn evaluate_into(
        &self,
        q: &[f64],
        external_force: Vector3<f64>,
        external_torque: Vector3<f64>,
        out: &mut Configuration,
    ) -> Result<()> {
        self.check_q(q)?;
        for (name, v) in [("external_force", external_force), ("external_torque", external_torque)]
        {
            if !v.iter().all(|x| x.is_finite()) {
                return Err(HydrusError::invalid(
                    name,
                    format!("{:?}", v.as_slice()),
                    "must be finite",
                ));
            }
        }
        let p = &self.params;
        let n = self.n_links();
        out.q.clear();
        out.q.extend_from_slice(q);
        self.kinematics_into(q, &mut out.link_origins, &mut out.link_yaws);

        // Mass properties in the root frame.
        let mut mass = 0.0;
        let mut moment = Vector3::zeros();
        for (i, b) in self.bodies.iter().enumerate() {
            let c = out.link_origins[i] + rot_z(out.link_yaws[i]) * b.com;
            mass += b.mass;
            moment += c * b.mass;
        }
        let cog = moment / mass;
        let mut inertia_root = Matrix3::zeros();
        for (i, b) in self.bodies.iter().enumerate() {
            let r = rot_z(out.link_yaws[i]);
            let d = out.link_origins[i] + r * b.com - cog;
            inertia_root += r * b.inertia * r.transpose() + parallel_axis(b.mass, &d);
        }
        let cog_yaw = out.link_yaws[p.baselink - 1];
        let rc = rot_z(cog_yaw);
        out.total_mass = mass;
        out.cog = cog;
        out.cog_yaw = cog_yaw;
        out.inertia = rc.transpose() * inertia_root * rc;

        // Rotors and allocation.
        out.rotor_positions.clear();
        out.rotor_positions_root.clear();
        out.allocation.clear();
        for i in 0..n {
            let root =
                out.link_origins[i] + rot_z(out.link_yaws[i]) * Vector3::from(p.links[i].rotor);
            let pc = rc.transpose() * (root - cog);
            out.rotor_positions_root.push(root);
            out.rotor_positions.push(pc);
            out.allocation.push(Vector4::new(pc.y, -pc.x, self.drag[i], 1.0));
        }
        out.external_force = external_force;
        out.external_torque = external_torque;
        let wrench = Vector4::new(
            -external_torque.x,
            -external_torque.y,
            -external_torque.z,
            mass * p.gravity - external_force.z,
        );
        let singular = statics::solve_allocation(&out.allocation, &wrench, &mut out.hover_thrust);
        let mean = out.hover_thrust.iter().sum::<f64>() / n as f64;
        out.thrust_variance =
            out.hover_thrust.iter().map(|f| (f - mean).powi(2)).sum::<f64>() / n as f64;

        // Feasibility, in the documented order: limits, collisions, allocation, thrust.
        out.infeasibility = q
            .iter()
            .enumerate()
            .find(|(_, v)| {
                **v < p.joint_min - JOINT_LIMIT_TOLERANCE
                    || **v > p.joint_max + JOINT_LIMIT_TOLERANCE
            })
            .map(|(joint, v)| Infeasibility::JointLimit { joint, value: *v });
        self.end_effectors_into(out);
        if out.infeasibility.is_none() {
            out.infeasibility = self.self_collision(out);
        }
        if out.infeasibility.is_none() && singular {
            out.infeasibility = Some(Infeasibility::SingularAllocation);
        }
        if out.infeasibility.is_none() {
            out.infeasibility = out
                .hover_thrust
                .iter()
                .enumerate()
                .find(|(_, f)| **f < p.thrust_min || **f > p.thrust_max)
                .map(|(rotor, f)| Infeasibility::ThrustOutOfLimits { rotor, thrust: *f });
        }

        out.authority = if singular || out.infeasibility.is_some() {
            [0.0; 3]
        } else {
            authority::control_authority(
                &out.allocation,
                &out.hover_thrust,
                p.thrust_min,
                p.thrust_max,
            )
        };
        out.fc_t_min = authority::fc_t_min(&out.allocation, p.thrust_max);
        out.fc_rp_min = authority::fc_rp_min(&out.allocation, p.thrust_max);

        // Hover joint statics: only the rotor drag moments act about the vertical joint axes.
        out.joint_torque.clear();
        for j in 0..n - 1 {
            let distal: f64 = (j + 1..n).map(|i| self.drag[i] * out.hover_thrust[i]).sum();
            out.joint_torque.push(-distal);
        }
        Ok(())
    }

    /// Link origins and yaws in the root frame for joint vector `q` (not checked).
    pub fn kinematics_into(&self, q: &[f64], origins: &mut Vec<Vector3<f64>>, yaws: &mut Vec<f64>) {
        origins.clear();
        yaws.clear();
        let mut o = Vector3::zeros();
        let mut yaw = 0.0;
        for i in 0..self.n_links() {
            origins.push(o);
            yaws.push(yaw);
            if i < q.len() {
                o += Vector3::new(yaw.cos(), yaw.sin(), 0.0) * self.params.link_length;
                yaw += q[i];
            }
        }
    }

    /// Sphere centres and planar Jacobians of the end effectors (needs the link kinematics).
    fn end_effectors_into(&self, out: &mut Configuration) {
        let n = self.n_links();
        match self.ee_local {
            Some(local) => {
                let head = out.link_origins[0] + rot_z(out.link_yaws[0]) * local[0];
                let tail = out.link_origins[n - 1] + rot_z(out.link_yaws[n - 1]) * local[1];
                out.ee_positions = Some([head, tail]);
                let jac = out.ee_jacobians.get_or_insert_with(|| [Vec::new(), Vec::new()]);
                for (k, (pos, link)) in [(head, 0usize), (tail, n - 1)].into_iter().enumerate() {
                    planar_jacobian_into(&pos, link, &out.link_origins, &mut jac[k]);
                }
            }
            None => {
                out.ee_positions = None;
                out.ee_jacobians = None;
            }
        }
    }

    fn self_collision(&self, c: &Configuration) -> Option<Infeasibility> {
        let p = &self.params;
        let n = self.n_links();
        let guard = p.rotor_guard_radius;
        let planar = |v: &Vector3<f64>| Vector2::new(v.x, v.y);
        for i in 0..n {
            for j in i + 2..n {
                let d = (planar(&c.rotor_positions_root[i]) - planar(&c.rotor_positions_root[j]))
                    .norm();
                if d < 2.0 * guard {
                    return Some(Infeasibility::SelfCollision {
                        a: Part::RotorGuard(i),
                        b: Part::RotorGuard(j),
                    });
                }
            }
        }
        if let (Some(ee), Some(pos)) = (&p.end_effector, &c.ee_positions) {
            let names = [Part::HeadEndEffector, Part::TailEndEffector];
            let own = [0, n - 1];
            for k in 0..2 {
                for i in (0..n).filter(|&i| i != own[k]) {
                    let d = (planar(&pos[k]) - planar(&c.rotor_positions_root[i])).norm();
                    if d < guard + ee.sphere_radius {
                        return Some(Infeasibility::SelfCollision {
                            a: names[k],
                            b: Part::RotorGuard(i),
                        });
                    }
                }
            }
            if (pos[0] - pos[1]).norm() < 2.0 * ee.sphere_radius {
                return Some(Infeasibility::SelfCollision { a: names[0], b: names[1] });
            }
        }
        None
    }

    /// Static joint torques holding `q` when forces `ee_forces` (root frame, N) act on the head
    /// and tail end-effector spheres; see [`JointStatics`] for the balance assumed.
    pub fn joint_torques(&self, q: &[f64], ee_forces: &[Vector3<f64>; 2]) -> Result<JointStatics> {
        statics::joint_torques(self, q, ee_forces)
    }

    /// Like [`RobotModel::joint_torques`] at an already evaluated configuration `c` (only its
    /// geometry and allocation are used, not its external wrench), writing into `out` and
    /// reusing its buffers: no heap allocation once `out` has held a result of this robot
    /// (n ≤ 8).
    pub fn joint_torques_into(
        &self,
        c: &Configuration,
        ee_forces: &[Vector3<f64>; 2],
        out: &mut JointStatics,
    ) -> Result<()> {
        statics::joint_torques_into(self, c, ee_forces, out)
    }
}

/// Planar Jacobian of point `pos` on link `link` with respect to
/// `[x_root, y_root, yaw_root, q_1..q_{n-1}]`, row-major `2 × (n + 2)`.
fn planar_jacobian_into(
    pos: &Vector3<f64>,
    link: usize,
    origins: &[Vector3<f64>],
    out: &mut Vec<f64>,
) {
    let n = origins.len();
    let cols = n + 2;
    out.clear();
    out.resize(2 * cols, 0.0);
    out[0] = 1.0;
    out[cols + 1] = 1.0;
    // Yaw of the root about its origin (the root frame's origin is link 1's).
    out[2] = -(pos.y - origins[0].y);
    out[cols + 2] = pos.x - origins[0].x;
    for j in 0..n - 1 {
        // Joint j sits at the origin of link j + 1 and moves links j + 1 .. n − 1.
        if link > j {
            let o = origins[j + 1];
            out[3 + j] = -(pos.y - o.y);
            out[cols + 3 + j] = pos.x - o.x;
        }
    }
}

pub(crate) fn merge(a: &Body, b: &Body) -> Body {
    let mass = a.mass + b.mass;
    let com = (a.com * a.mass + b.com * b.mass) / mass;
    let inertia = a.inertia
        + parallel_axis(a.mass, &(a.com - com))
        + b.inertia
        + parallel_axis(b.mass, &(b.com - com));
    Body { mass, com, inertia }
}

/// 4×4 helper used by the statics and authority code.
pub(crate) fn gram(cols: &[Vector4<f64>]) -> Matrix4<f64> {
    cols.iter().fold(Matrix4::zeros(), |acc, c| acc + c * c.transpose())
}
