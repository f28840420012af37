//! Read-backs and in-place load changes for validation probes: the mass properties rapier
//! holds for a body, and replacing a scripted load while a probe runs (a feedback force).

use nalgebra::{Matrix3, Vector3};

use hydrus_core::error::{HydrusError, Result};

use super::{BodyRef, Disturbance, SimWorld};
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

impl SimWorld {
    /// The mass, centre of mass and inertia rapier uses for body `b` (after the colliders'
    /// contributions, which are zero for the robot's massless parts), or `None` if the body does
    /// not exist.
    pub fn mass_readback(&self, b: BodyRef) -> Option<MassReadback> {
        let h = self.body_handle(b)?;
        let rb = &self.world.bodies[h];
        let mp = rb.mass_properties().local_mprops;
        let local = mp.reconstruct_inertia_matrix();
        Some(MassReadback {
            mass: rb.mass(),
            com: to_n(mp.local_com),
            inertia: Matrix3::from_fn(|i, j| local.col(j)[i]),
        })
    }

    /// Replaces the `i`-th scripted disturbance (in the order they were added) by `d`, with the
    /// checks of [`SimWorld::add_disturbance`]: a probe's feedback load changed between steps.
    pub fn replace_disturbance(&mut self, i: usize, d: Disturbance) -> Result<()> {
        if i >= self.disturbances.len() {
            return Err(HydrusError::invalid("disturbance index", i, "no such disturbance"));
        }
        self.add_disturbance(d)?;
        let d = self.disturbances.pop().expect("just added");
        self.disturbances[i] = d;
        Ok(())
    }

    /// Number of scripted disturbances.
    pub fn disturbance_count(&self) -> usize {
        self.disturbances.len()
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

impl SimWorld {
    /// Every collider of the ground, the box and the robot (parts in insertion order, then the
    /// end-effector spheres), read from rapier: the contact geometry another engine's model of
    /// this world must copy.
    pub fn collider_readback(&self) -> Vec<ColliderReadback> {
        let mut out = Vec::new();
        let mut add = |h: ColliderHandle, body: Option<BodyRef>, end_effector: bool| {
            let c = &self.world.colliders[h];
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
        add(self.ground, None, false);
        if let Some((_, bc)) = self.box_handles {
            add(bc, Some(BodyRef::Box), false);
        }
        for &h in &self.robot_parts {
            let parent = self.world.colliders[h].parent();
            let link = self.links.iter().position(|l| Some(*l) == parent);
            add(h, link.map(BodyRef::Link), false);
        }
        if let Some(s) = self.spheres {
            let n = self.links.len();
            add(s[0], Some(BodyRef::Link(0)), true);
            add(s[1], Some(BodyRef::Link(n - 1)), true);
        }
        out
    }
}
