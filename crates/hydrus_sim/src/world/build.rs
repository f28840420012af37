//! How [`SimWorld::new`] builds the world: the checks on its inputs, rapier's integration
//! parameters, then the ground, the box, the robot's links with their colliders, the
//! end-effector spheres and the joints (inserted in that order: rapier's handles, and with them
//! the solver's order, follow it), and the check that no two bodies start inside each other.

use nalgebra::{UnitQuaternion, Vector3};
use rapier3d_f64::parry::query;
use rapier3d_f64::prelude::*;

use hydrus_core::control::Sensors;
use hydrus_core::error::{HydrusError, Result};
use hydrus_core::model::rot_z;
use hydrus_core::{BoxParams, Params, RobotModel, RobotParams};

use super::actuators::RotorState;
use super::{Contacts, InitialState, SimWorld};
use crate::convert::{mat_to_g, pose, to_g};
use crate::params::SimParams;
use crate::sensors::{ForceTorque, Imu, Mocap};

/// Radius of the link beam capsules, m.
const LINK_RADIUS: f64 = 0.015;
/// Half thickness of the rotor-guard discs, m.
const GUARD_HALF_HEIGHT: f64 = 0.01;
/// Radius of the leg feet, m.
const FOOT_RADIUS: f64 = 0.01;
/// Lateral offset of the lab's end legs from the link ends, m (`leg1` at 0.04116 on link1).
const END_LEG_OFFSET: f64 = 0.04116;
/// Allowed initial penetration between bodies, m.
pub(super) const OVERLAP_TOLERANCE: f64 = 1e-3;

/// The ground's own friction coefficient in a world without a box.
///
/// With a box the ground takes `BoxParams::mu`, so that box–ground friction is exactly the
/// box's μ (the box's own coefficient is 1 and coefficients multiply). Without one, the ground
/// only meets the robot and a payload bar: this value then sets the feet–ground friction to
/// `GROUND_FRICTION_NO_BOX × SimParams::robot_friction` (the same as over the paper's box,
/// whose μ is also 0.5) and the bar–ground friction to exactly this value.
const GROUND_FRICTION_NO_BOX: f64 = 0.5;

/// Collision groups of the ground: it touches everything.
fn ground_groups() -> InteractionGroups {
    InteractionGroups::new(Group::GROUP_1, Group::ALL, InteractionTestMode::And)
}

/// Collision groups of a robot's colliders: robot `index` of a world with several robots, or
/// `None` for the single world's robot.
///
/// Robot parts touch the ground and the box (and a payload), never their own robot's parts:
/// self-collision is the model's business (rotor guards), not the contact solver's. With several
/// robots, robot i is also a member of group `GROUP_5 << i` and touches every other robot's
/// group, so two robots collide with each other (at most [`MAX_ROBOTS`]).
pub(super) fn robot_groups(index: Option<usize>) -> InteractionGroups {
    let own = index.map_or(Group::empty(), robot_group);
    let others = index.map_or(Group::empty(), |_| Group::from_bits_truncate(OTHER_ROBOTS) - own);
    InteractionGroups::new(
        Group::GROUP_2 | own,
        Group::GROUP_1 | Group::GROUP_3 | Group::GROUP_4 | others,
        InteractionTestMode::And,
    )
}

/// The most robots one world can hold (one collision group each, groups 5 to 32).
pub const MAX_ROBOTS: usize = 28;

/// The collision groups 5 to 32: one per robot of a world with several robots.
const OTHER_ROBOTS: u32 = !0b1111;

/// Robot `index`'s own collision group (`index` < [`MAX_ROBOTS`]).
fn robot_group(index: usize) -> Group {
    Group::from_bits_truncate(Group::GROUP_5.bits() << index)
}

/// Collision groups of the box: it touches everything.
fn box_groups() -> InteractionGroups {
    InteractionGroups::new(Group::GROUP_3, Group::ALL, InteractionTestMode::And)
}

impl SimWorld {
    /// Builds the world; errors on bad parameters, a wrong `q` length or overlapping bodies.
    pub fn new(
        robot: &RobotParams,
        box_params: Option<&BoxParams>,
        params: &SimParams,
        init: &InitialState,
    ) -> Result<Self> {
        let model = checked_model(robot, box_params, params, init)?;
        let mut world = physics_world(robot.gravity, params);
        let ground = insert_ground(&mut world, box_params);
        let box_handles = box_params.map(|b| insert_box(&mut world, b, init.box_pose));
        let (links, robot_parts) =
            insert_links(&mut world, &model, params, init, robot_groups(None))?;
        let spheres = insert_end_effectors(&mut world, &model, &links, robot_groups(None));
        let joints = insert_joints(&mut world, &model, &links);
        compute_mass_properties(&mut world);
        let n = links.len();
        let mut sim = Self {
            model,
            box_params: box_params.cloned(),
            params: params.clone(),
            world,
            links,
            joints,
            spheres,
            robot_parts,
            ground,
            box_handles,
            rotors: RotorState::new(n, params),
            joint_torque: vec![0.0; n - 1],
            joint_truth: vec![(0.0, 0.0); n - 1],
            thrust_cmd: vec![0.0; n],
            downwash: (Vector3::zeros(), Vector3::zeros()),
            contacts: Contacts::default(),
            contact_table: Vec::new(),
            disturbances: Vec::new(),
            schedule: Vec::new(),
            payload: None,
            mocap: Mocap::new(params),
            imu: Imu::new(params),
            ft: [ForceTorque::new(params, 0), ForceTorque::new(params, 1)],
            sensors: Sensors::default(),
            step: 0,
        };
        sim.check_overlaps()?;
        sim.read_sensors();
        Ok(sim)
    }

    /// A readable name of collider `c` for error messages.
    fn collider_name(&self, c: ColliderHandle) -> String {
        if c == self.ground {
            return "ground".into();
        }
        if self.box_handles.is_some_and(|(_, bc)| bc == c) {
            return "box".into();
        }
        if let Some(s) = self.spheres {
            if s[0] == c {
                return "head end-effector sphere".into();
            }
            if s[1] == c {
                return "tail end-effector sphere".into();
            }
        }
        let link = self.world.colliders[c]
            .parent()
            .and_then(|p| self.links.iter().position(|h| *h == p))
            .map_or(0, |i| i + 1);
        format!("a part of link {link}")
    }

    /// Errors if any two bodies that can touch start more than 1 mm inside each other.
    fn check_overlaps(&self) -> Result<()> {
        let mut movers: Vec<ColliderHandle> = self.robot_parts.clone();
        if let Some(s) = self.spheres {
            movers.extend(s);
        }
        let mut fixed = vec![self.ground];
        if let Some((_, bc)) = self.box_handles {
            fixed.push(bc);
            movers.push(bc);
        }
        for &a in &movers {
            for &b in &fixed {
                if a == b {
                    continue;
                }
                if let Some(depth) = penetration(&self.world, a, b) {
                    return Err(HydrusError::invalid(
                        "initial state",
                        format!(
                            "{} inside {} by {:.1} mm",
                            self.collider_name(a),
                            self.collider_name(b),
                            depth * 1e3
                        ),
                        "bodies must not overlap at the start",
                    ));
                }
            }
        }
        Ok(())
    }
}

/// How deep collider `a` of `world` starts inside collider `b`, m, when deeper than
/// [`OVERLAP_TOLERANCE`].
pub(super) fn penetration(
    world: &PhysicsWorld,
    a: ColliderHandle,
    b: ColliderHandle,
) -> Option<f64> {
    let (ca, cb) = (&world.colliders[a], &world.colliders[b]);
    match query::contact(ca.position(), ca.shape(), cb.position(), cb.shape(), 0.0) {
        Ok(Some(c)) if c.dist < -OVERLAP_TOLERANCE => Some(-c.dist),
        _ => None,
    }
}

/// Validates the parameters and the initial state and builds the robot model.
pub(super) fn checked_model(
    robot: &RobotParams,
    box_params: Option<&BoxParams>,
    params: &SimParams,
    init: &InitialState,
) -> Result<RobotModel> {
    params.validate()?;
    if let Some(b) = box_params {
        b.validate()?;
    }
    let model = RobotModel::new(robot.clone())?;
    model.check_q(&init.q)?;
    let v = init.robot_position;
    if !v.iter().all(|x| x.is_finite()) {
        return Err(HydrusError::invalid(
            "robot_position",
            format!("{:?}", v.as_slice()),
            "must be finite",
        ));
    }
    Ok(model)
}

/// An empty rapier world with gravity `gravity` (m/s², along −z) and the integration
/// parameters of the contact model (see the module docs of `world`).
pub(super) fn physics_world(gravity: f64, params: &SimParams) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::new(0.0, 0.0, -gravity);
    let ip = &mut world.integration_parameters;
    ip.dt = params.dt;
    ip.num_solver_iterations = params.solver_iterations;
    ip.contact_recycling = false;
    ip.friction_model = FrictionModel::Coulomb;
    let soft = SpringCoefficients::new(params.contact_frequency, params.contact_damping_ratio);
    ip.contact_softness = soft;
    ip.static_contact_softness = soft;
    ip.friction_in_bias_pass = true;
    ip.max_ccd_substeps = 0;
    world
}

/// The ground: a fixed 100 m × 100 m slab with its top face at z = 0, friction `BoxParams::mu`
/// with a box and [`GROUND_FRICTION_NO_BOX`] without.
pub(super) fn insert_ground(
    world: &mut PhysicsWorld,
    box_params: Option<&BoxParams>,
) -> ColliderHandle {
    let mu = box_params.map_or(GROUND_FRICTION_NO_BOX, |b| b.mu);
    let (_, ground) = world.insert(
        RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -0.5)),
        ColliderBuilder::cuboid(50.0, 50.0, 0.5)
            .friction(mu)
            .friction_combine_rule(CoefficientCombineRule::Multiply)
            .collision_groups(ground_groups()),
    );
    ground
}

/// The box at `at` (centre, orientation), by default flat with its pivot edge at the origin.
pub(super) fn insert_box(
    world: &mut PhysicsWorld,
    b: &BoxParams,
    at: Option<(Vector3<f64>, UnitQuaternion<f64>)>,
) -> (RigidBodyHandle, ColliderHandle) {
    let (centre, rot) = at.unwrap_or_else(|| {
        (Vector3::new(b.length / 2.0, 0.0, b.height / 2.0), UnitQuaternion::identity())
    });
    world.insert(
        RigidBodyBuilder::dynamic().pose(pose(&centre, &rot)).can_sleep(false),
        ColliderBuilder::cuboid(b.length / 2.0, b.width / 2.0, b.height / 2.0)
            .mass(b.mass)
            .friction(1.0)
            .friction_combine_rule(CoefficientCombineRule::Multiply)
            .collision_groups(box_groups()),
    )
}

/// One rigid body per link at the initial configuration, carrying the link's mass properties
/// and its massless colliders: the beam capsule, the rotor guard and the legs' feet (one leg per
/// link, the tail link two). Returns the bodies and the colliders in insertion order.
pub(super) fn insert_links(
    world: &mut PhysicsWorld,
    model: &RobotModel,
    params: &SimParams,
    init: &InitialState,
    groups: InteractionGroups,
) -> Result<(Vec<RigidBodyHandle>, Vec<ColliderHandle>)> {
    let robot = model.params();
    let n = model.n_links();
    let cfg = model.at(&init.q, Vector3::zeros(), Vector3::zeros())?;
    let mut links = Vec::with_capacity(n);
    let mut robot_parts = Vec::new();
    let part = |b: ColliderBuilder| {
        b.density(0.0)
            .friction(params.robot_friction)
            .friction_combine_rule(CoefficientCombineRule::Multiply)
            .collision_groups(groups)
    };
    for i in 0..n {
        let r_local = UnitQuaternion::from_rotation_matrix(
            &nalgebra::Rotation3::from_matrix_unchecked(rot_z(cfg.link_yaws[i])),
        );
        let rot = init.robot_orientation * r_local;
        let origin = init.robot_position + init.robot_orientation * cfg.link_origins[i];
        let mp = MassProperties::with_inertia_matrix(
            to_g(&model.body_com(i)),
            model.body_mass(i),
            mat_to_g(&model.body_inertia(i)),
        );
        let h = world.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(pose(&origin, &rot))
                .additional_mass_properties(mp)
                .can_sleep(false),
        );
        let l = robot.link_length;
        robot_parts.push(
            world.insert_collider(
                part(ColliderBuilder::capsule_x(l / 2.0 - LINK_RADIUS, LINK_RADIUS))
                    .translation(Vector::new(l / 2.0, 0.0, 0.0)),
                Some(h),
            ),
        );
        let rp = robot.links[i].rotor;
        robot_parts.push(
            world.insert_collider(
                part(ColliderBuilder::cylinder(GUARD_HALF_HEIGHT, robot.rotor_guard_radius))
                    .translation(Vector::new(rp[0], rp[1], rp[2]))
                    .rotation(Vector::new(std::f64::consts::FRAC_PI_2, 0.0, 0.0)),
                Some(h),
            ),
        );
        let mut legs = vec![if i == 0 { END_LEG_OFFSET } else { 0.0 }];
        if i == n - 1 {
            legs.push(l - END_LEG_OFFSET);
        }
        for x in legs {
            robot_parts.push(world.insert_collider(
                part(ColliderBuilder::ball(FOOT_RADIUS)).translation(Vector::new(
                    x,
                    0.0,
                    -robot.leg_length + FOOT_RADIUS,
                )),
                Some(h),
            ));
        }
        links.push(h);
    }
    Ok((links, robot_parts))
}

/// The end-effector spheres on the head and tail links (massless, friction
/// `EndEffectorParams::friction`), if the robot has end effectors.
pub(super) fn insert_end_effectors(
    world: &mut PhysicsWorld,
    model: &RobotModel,
    links: &[RigidBodyHandle],
    groups: InteractionGroups,
) -> Option<[ColliderHandle; 2]> {
    let (Some(ee), Some(local)) = (&model.params().end_effector, model.ee_local()) else {
        return None;
    };
    let n = links.len();
    let mut hs = [ColliderHandle::invalid(); 2];
    for (k, (link, p)) in [(0, local[0]), (n - 1, local[1])].into_iter().enumerate() {
        hs[k] = world.insert_collider(
            ColliderBuilder::ball(ee.sphere_radius)
                .translation(to_g(&p))
                .density(0.0)
                .friction(ee.friction)
                .friction_combine_rule(CoefficientCombineRule::Multiply)
                .collision_groups(groups),
            Some(links[link]),
        );
    }
    Some(hs)
}

/// Revolute joints about z between consecutive links, at the end of the parent link; linked
/// bodies do not collide.
pub(super) fn insert_joints(
    world: &mut PhysicsWorld,
    model: &RobotModel,
    links: &[RigidBodyHandle],
) -> Vec<ImpulseJointHandle> {
    let length = model.params().link_length;
    links
        .windows(2)
        .map(|pair| {
            let j = RevoluteJointBuilder::new(Vector::Z)
                .local_anchor1(Vector::new(length, 0.0, 0.0))
                .local_anchor2(Vector::ZERO)
                .contacts_enabled(false);
            world.impulse_joints.insert(pair[0], pair[1], j, true)
        })
        .collect()
}

/// Computes every body's mass properties from its colliders now: rapier would only do it at the
/// first step, and every query (centre of mass, inertia) must be valid from the start.
pub(super) fn compute_mass_properties(world: &mut PhysicsWorld) {
    let (bodies, colliders) = (&mut world.bodies, &world.colliders);
    for (_, rb) in bodies.iter_mut() {
        rb.recompute_mass_properties_from_colliders(colliders);
    }
}
