//! Read-backs for validation: the mass properties and the colliders rapier holds, the contact
//! geometry and inertia another engine's model of this world must copy.

use nalgebra::{Matrix3, Vector3};

use super::{BodyRef, World};
use rapier3d_f64::prelude::ColliderHandle;

use crate::convert::{rot_to_n, to_n};

/// Mass properties of one rigid body as the physics engine holds them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassReadback {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the body frame (a link frame, or the box centre), m.
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, body axes, kg·m².
    pub inertia: Matrix3<f64>,
}

impl World {
    /// The mass, centre of mass and inertia rapier uses for body `b` of robot `robot` (after
    /// the colliders' contributions, which are zero for the robot's massless parts), or `None`
    /// if the body does not exist (the robot index only matters for a link).
    pub fn mass_readback(&self, robot: usize, b: BodyRef) -> Option<MassReadback> {
        let h = self.body_handle(robot, b)?;
        let rb = &self.physics.bodies[h];
        let mp = rb.mass_properties().local_mprops;
        let local = mp.reconstruct_inertia_matrix();
        Some(MassReadback {
            mass: rb.mass(),
            com: to_n(mp.local_com),
            inertia: Matrix3::from_fn(|i, j| local.col(j)[i]),
        })
    }
}

/// The shape of a collider, in its own frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ShapeReadback {
    /// A sphere of `radius`, m.
    Ball {
        /// Radius, m.
        radius: f64,
    },
    /// A capsule around the segment `a`–`b` (collider frame, m) of `radius`, m.
    Capsule {
        /// Segment start, m.
        a: Vector3<f64>,
        /// Segment end, m.
        b: Vector3<f64>,
        /// Radius, m.
        radius: f64,
    },
    /// A cylinder along the collider's y axis.
    Cylinder {
        /// Half its length along y, m.
        half_height: f64,
        /// Radius, m.
        radius: f64,
    },
    /// A box with these half extents along the collider's axes, m.
    Cuboid {
        /// Half extents, m.
        half_extents: Vector3<f64>,
    },
}

/// One collider of the world as the physics engine holds it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColliderReadback {
    /// The body it is attached to; `None` for the fixed ground.
    pub body: Option<BodyRef>,
    /// True for the two end-effector spheres.
    pub end_effector: bool,
    /// Its shape.
    pub shape: ShapeReadback,
    /// Position of the collider frame in the body frame (the world for the ground), m.
    pub position: Vector3<f64>,
    /// Orientation of the collider frame in the body frame.
    pub orientation: nalgebra::UnitQuaternion<f64>,
    /// Its own friction coefficient (pairs multiply theirs).
    pub friction: f64,
}

impl World {
    /// Every collider of the ground, the box and robot `robot` (parts in insertion order, then
    /// the end-effector spheres), read from rapier: the contact geometry another engine's model
    /// of this world must copy.
    ///
    /// # Panics
    /// If `robot` is not a robot of this world.
    pub fn collider_readback(&self, robot: usize) -> Vec<ColliderReadback> {
        let mut out = Vec::new();
        let mut add = |h: ColliderHandle, body: Option<BodyRef>, end_effector: bool| {
            let c = &self.physics.colliders[h];
            let s = c.shape();
            let shape = if let Some(b) = s.as_ball() {
                ShapeReadback::Ball { radius: b.radius }
            } else if let Some(k) = s.as_capsule() {
                ShapeReadback::Capsule {
                    a: to_n(k.segment.a),
                    b: to_n(k.segment.b),
                    radius: k.radius,
                }
            } else if let Some(y) = s.as_cylinder() {
                ShapeReadback::Cylinder { half_height: y.half_height, radius: y.radius }
            } else if let Some(q) = s.as_cuboid() {
                ShapeReadback::Cuboid { half_extents: to_n(q.half_extents) }
            } else {
                unreachable!("the world builds balls, capsules, cylinders and cuboids only")
            };
            // The ground is reported in the world, everything else in its body's frame.
            let pose = match body {
                None => *c.position(),
                Some(_) => c.position_wrt_parent().copied().unwrap_or(*c.position()),
            };
            out.push(ColliderReadback {
                body,
                end_effector,
                shape,
                position: to_n(pose.translation),
                orientation: rot_to_n(pose.rotation),
                friction: c.friction(),
            });
        };
        let rig = &self.robots[robot];
        add(self.scene.ground, None, false);
        if let Some((_, bc)) = self.scene.box_handles {
            add(bc, Some(BodyRef::Box), false);
        }
        for &h in &rig.parts {
            let parent = self.physics.colliders[h].parent();
            let link = rig.links.iter().position(|l| Some(*l) == parent);
            add(h, link.map(BodyRef::Link), false);
        }
        if let Some(s) = rig.spheres {
            let n = rig.links.len();
            add(s[0], Some(BodyRef::Link(0)), true);
            add(s[1], Some(BodyRef::Link(n - 1)), true);
        }
        out
    }
}
