//! How [`World::new`] builds the world: the checks on its inputs, rapier's integration
//! parameters, then the ground, the box, and per robot its links with their colliders, the
//! end-effector spheres and the joints (inserted in that order: rapier's handles, and with them
//! the solver's order, follow it), and the check that no two bodies start inside each other.

use nalgebra::{UnitQuaternion, Vector3};
use rapier3d_f64::parry::query;
use rapier3d_f64::prelude::*;

use hydrus_core::control::Sensors;
use hydrus_core::error::{HydrusError, Result};
use hydrus_core::model::rot_z;
use hydrus_core::{BoxParams, Params, RobotModel};

use super::actuators::RotorState;
use super::rig::{RobotRig, RobotSpec, robot_seed};
use super::{Contacts, Scene, World};
use crate::convert::{mat_to_g, pose, to_g};
use crate::faults::FaultSet;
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

/// Collision groups of robot `index`'s colliders.
///
/// Robot parts touch the ground and the box (and a payload), never their own robot's parts:
/// self-collision is the model's business (rotor guards), not the contact solver's. Robot i is
/// also a member of group `GROUP_5 << i` and touches every other robot's group, so two robots
/// collide with each other (at most [`MAX_ROBOTS`]).
fn robot_groups(index: usize) -> InteractionGroups {
    let own = robot_group(index);
    let others = Group::from_bits_truncate(OTHER_ROBOTS) - own;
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

impl World {
    /// Builds the world: the ground, the box at `box_pose` (centre, orientation; `None`: flat
    /// with its pivot edge at the origin) and `robots` in their order.
    ///
    /// Errors on an empty list, bad parameters, a wrong `q` length, robots of different
    /// gravity, or bodies that start inside each other (a robot inside the ground, the box or
    /// another robot, or the box inside the ground). With several robots the fields are named
    /// `robots[i].<field>` and the parts `robot i: …`. The insertion order (ground, box, then
    /// per robot its links, spheres and joints) fixes rapier's handles and with them the
    /// solver's order.
    pub fn new(
        robots: &[RobotSpec],
        box_params: Option<&BoxParams>,
        box_pose: Option<(Vector3<f64>, UnitQuaternion<f64>)>,
        params: &SimParams,
    ) -> Result<Self> {
        if robots.is_empty() {
            return Err(HydrusError::invalid("robots", "[]", "needs at least one robot"));
        }
        if robots.len() > MAX_ROBOTS {
            return Err(HydrusError::invalid(
                "robots",
                format!("{} robots", robots.len()),
                format!("at most {MAX_ROBOTS} (one collision group each)"),
            ));
        }
        let several = robots.len() > 1;
        let named = |i: usize| {
            move |e: HydrusError| if several { e.under(&format!("robots[{i}]")) } else { e }
        };
        params.validate()?;
        if let Some(b) = box_params {
            b.validate()?;
        }
        let g = robots[0].params.gravity;
        let mut models = Vec::with_capacity(robots.len());
        for (i, r) in robots.iter().enumerate() {
            let m = checked_model(r).map_err(named(i))?;
            if r.params.gravity != g {
                return Err(HydrusError::invalid(
                    format!("robots[{i}].gravity"),
                    r.params.gravity,
                    format!("every robot must share the world's gravity {g}"),
                ));
            }
            models.push(m);
        }
        let mut physics = physics_world(g, params);
        let ground = insert_ground(&mut physics, box_params);
        let box_handles = box_params.map(|b| insert_box(&mut physics, b, box_pose));
        let mut rigs = Vec::with_capacity(robots.len());
        for (i, (model, spec)) in models.into_iter().zip(robots).enumerate() {
            let groups = robot_groups(i);
            let (links, parts) =
                insert_links(&mut physics, &model, params, spec, groups).map_err(named(i))?;
            let spheres = insert_end_effectors(&mut physics, &model, &links, groups);
            let joints = insert_joints(&mut physics, &model, &links);
            let n = links.len();
            let p = SimParams { seed: robot_seed(params.seed, i), ..params.clone() };
            rigs.push(RobotRig {
                rotors: RotorState::new(n, params),
                joint_torque: vec![0.0; n - 1],
                joint_truth: vec![(0.0, 0.0); n - 1],
                thrust_cmd: vec![0.0; n],
                contacts: Contacts::default(),
                table: Vec::new(),
                loads: vec![None; n],
                mocap: Mocap::new(&p),
                imu: Imu::new(&p),
                ft: [ForceTorque::new(&p, 0), ForceTorque::new(&p, 1)],
                sensors: Sensors::default(),
                faults: FaultSet::default(),
                params: p,
                model,
                links,
                joints,
                spheres,
                parts,
            });
        }
        compute_mass_properties(&mut physics);
        let mut owner = Vec::new();
        for (r, rig) in rigs.iter().enumerate() {
            let np = rig.parts.len();
            let spheres = rig.spheres.into_iter().flatten().enumerate().map(|(k, h)| (np + k, h));
            for (slot, h) in rig.parts.iter().copied().enumerate().chain(spheres) {
                let idx = h.into_raw_parts().0 as usize;
                if owner.len() <= idx {
                    owner.resize(idx + 1, None);
                }
                owner[idx] = Some((r, slot));
            }
        }
        let scene = Scene {
            box_params: box_params.cloned(),
            ground,
            box_handles,
            owner,
            payload: None,
            schedule: Vec::new(),
            box_hold: None,
            jets: Vec::new(),
            downwash: (Vector3::zeros(), Vector3::zeros()),
            box_ground: (Vector3::zeros(), Vector3::zeros()),
            disturbances: Vec::new(),
            box_load: None,
            robot_contact: (0, 0.0),
        };
        let mut w = Self { params: params.clone(), physics, scene, robots: rigs, step: 0 };
        w.check_overlaps()?;
        for r in 0..w.robots.len() {
            w.read_sensors(r);
        }
        Ok(w)
    }

    /// Errors if any robot starts more than 1 mm inside the ground, the box or another robot,
    /// or the box inside the ground.
    fn check_overlaps(&self) -> Result<()> {
        let (ground, box_c) = (self.scene.ground, self.scene.box_handles.map(|(_, c)| c));
        let fixed: Vec<ColliderHandle> = std::iter::once(ground).chain(box_c).collect();
        let mut movers: Vec<(Option<usize>, ColliderHandle)> = Vec::new();
        for (r, rig) in self.robots.iter().enumerate() {
            let all = rig.parts.iter().copied().chain(rig.spheres.into_iter().flatten());
            movers.extend(all.map(|h| (Some(r), h)));
        }
        movers.extend(box_c.map(|c| (None, c)));
        let several = self.robots.len() > 1;
        let who = |r: Option<usize>, c: ColliderHandle| match r {
            Some(r) if several => format!("robot {r}: {}", self.collider_name(c)),
            _ => self.collider_name(c),
        };
        let overlap = |what: String, why: &str| HydrusError::invalid("initial state", what, why);
        for &(r, a) in &movers {
            for &b in fixed.iter().filter(|b| **b != a) {
                if let Some(depth) = penetration(&self.physics, a, b) {
                    let what =
                        format!("{} inside {} by {:.1} mm", who(r, a), who(None, b), depth * 1e3);
                    return Err(overlap(what, "bodies must not overlap at the start"));
                }
            }
        }
        for (i, &(ra, a)) in movers.iter().enumerate() {
            for &(rb, b) in &movers[i + 1..] {
                if ra.is_none() || rb.is_none() || ra == rb {
                    continue;
                }
                if let Some(depth) = penetration(&self.physics, a, b) {
                    let what =
                        format!("{} inside {} by {:.1} mm", who(ra, a), who(rb, b), depth * 1e3);
                    return Err(overlap(what, "robots must not overlap at the start"));
                }
            }
        }
        Ok(())
    }

    /// A readable name of collider `c` (without its robot) for error messages.
    fn collider_name(&self, c: ColliderHandle) -> String {
        if c == self.scene.ground {
            return "ground".into();
        }
        if self.scene.box_handles.is_some_and(|(_, bc)| bc == c) {
            return "box".into();
        }
        match self.scene.owner.get(c.into_raw_parts().0 as usize).copied().flatten() {
            Some((r, slot)) => {
                let rig = &self.robots[r];
                let np = rig.parts.len();
                if slot == np {
                    return "head end-effector sphere".into();
                }
                if slot == np + 1 {
                    return "tail end-effector sphere".into();
                }
                let link = self.physics.colliders[c]
                    .parent()
                    .and_then(|p| rig.links.iter().position(|h| *h == p))
                    .map_or(0, |i| i + 1);
                format!("a part of link {link}")
            }
            None => "a collider".into(),
        }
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

/// Validates one robot's parameters and start and builds its model.
fn checked_model(spec: &RobotSpec) -> Result<RobotModel> {
    let model = RobotModel::new(spec.params.clone())?;
    model.check_q(&spec.q)?;
    let v = spec.position;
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
fn physics_world(gravity: f64, params: &SimParams) -> PhysicsWorld {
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
fn insert_ground(world: &mut PhysicsWorld, box_params: Option<&BoxParams>) -> ColliderHandle {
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
fn insert_box(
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
fn insert_links(
    world: &mut PhysicsWorld,
    model: &RobotModel,
    params: &SimParams,
    init: &RobotSpec,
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
        let rot = init.orientation * r_local;
        let origin = init.position + init.orientation * cfg.link_origins[i];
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
fn insert_end_effectors(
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
fn insert_joints(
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
fn compute_mass_properties(world: &mut PhysicsWorld) {
    let (bodies, colliders) = (&mut world.bodies, &world.colliders);
    for (_, rb) in bodies.iter_mut() {
        rb.recompute_mass_properties_from_colliders(colliders);
    }
}
