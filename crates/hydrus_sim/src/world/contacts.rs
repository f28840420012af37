//! Contact-force readout: the forces of the last physics step on the end-effector spheres, the
//! box and the robot, summed from the solver's contact impulses.

use nalgebra::Vector3;
use rapier3d_f64::prelude::*;
use rapier3d_f64::utils::OrthonormalBasis;

use super::World;
use crate::convert::to_n;

/// Contact forces of one step (world frame, N).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Contacts {
    /// Contact force on each end-effector sphere (from the box and the ground).
    pub ee_force: [Vector3<f64>; 2],
    /// Contact torque on each sphere about its centre.
    pub ee_torque: [Vector3<f64>; 2],
    /// Force of the ground on the box.
    pub ground_force: Vector3<f64>,
    /// Force-weighted centroid of the box–ground contact points (the pivot), m.
    pub ground_point: Vector3<f64>,
    /// Force of robot parts other than the spheres on the box (should stay zero).
    pub robot_box_force: Vector3<f64>,
    /// Total ground force on the robot (legs and any other part).
    pub robot_ground_force: Vector3<f64>,
}

/// Force and torque (world) on one collider from one contact partner.
pub(super) type PairWrench = (Vector3<f64>, Vector3<f64>);

/// Adds one robot's contact table to `c`, in the fixed order of its rows (`np` robot parts,
/// then the two end-effector spheres; columns [`GROUND`], [`BOX`], [`PAYLOAD`]): every wrench on
/// each sphere (when the robot has them), the parts' force on the box, and every row's ground
/// force.
fn sum_contact_table(
    table: &[[Option<PairWrench>; 3]],
    np: usize,
    spheres: bool,
    c: &mut Contacts,
) {
    if spheres {
        for k in 0..2 {
            for (f, tq) in table[np + k].iter().flatten() {
                c.ee_force[k] += f;
                c.ee_torque[k] += tq;
            }
        }
    }
    for row in &table[..np] {
        if let Some((f, _)) = row[BOX] {
            c.robot_box_force += f;
        }
    }
    for row in &table[..np + 2] {
        if let Some((f, _)) = row[GROUND] {
            c.robot_ground_force += f;
        }
    }
}

/// What a robot collider touches in the contact table: column 0 the ground, 1 the box, 2 the
/// payload bar.
const GROUND: usize = 0;
const BOX: usize = 1;
const PAYLOAD: usize = 2;

impl World {
    /// Contacts-readout stage: reads the contact forces of the last step in one pass over the
    /// narrow phase's touching pairs (a dozen per robot), sorted into each robot's table of its
    /// colliders (parts, then spheres) by partner (ground, box, payload); pairs of two robots
    /// are counted in [`World::robot_contact`]. The sums then run in the fixed order of the
    /// table, not the contact graph's order, and a pair without solver contacts contributes
    /// exactly zero either way, so the readout is bit-identical to summing over every collider
    /// combination.
    pub(super) fn read_contacts(&mut self) {
        let scene = &self.scene;
        let ground = scene.ground;
        let box_c = scene.box_handles.map(|(_, c)| c);
        let payload_c = scene.payload.as_ref().map(|p| p.collider);
        let nan = Vector3::new(f64::NAN, f64::NAN, f64::NAN);
        // No box–ground contact: no pivot point.
        let mut box_ground =
            (Vector3::zeros(), if box_c.is_some() { nan } else { Vector3::zeros() });
        for r in &mut self.robots {
            r.table.clear();
            r.table.resize(r.parts.len() + 2, [None; 3]);
        }
        let dt = self.params.dt;
        let (mut touching, mut robot_contact) = (false, 0.0_f64);
        let owner =
            |h: ColliderHandle| scene.owner.get(h.into_raw_parts().0 as usize).copied().flatten();
        let target = |h: ColliderHandle| {
            if h == ground {
                Some(GROUND)
            } else if Some(h) == box_c {
                Some(BOX)
            } else if Some(h) == payload_c {
                Some(PAYLOAD)
            } else {
                None
            }
        };
        for pair in self.physics.narrow_phase.contact_pairs() {
            if !pair.has_any_active_contact() {
                continue;
            }
            let (a, b) = (pair.collider1, pair.collider2);
            let (owner_a, owner_b) = (owner(a), owner(b));
            if let (Some((ra, _)), Some((rb, _))) = (owner_a, owner_b)
                && ra != rb
            {
                let (f, _, _, _) = pair_wrench_in(&self.physics, dt, pair, a);
                touching = true;
                robot_contact = robot_contact.max(f.norm());
                continue;
            }
            let (t, robot_c, robot_owner) = match (target(a), target(b)) {
                (Some(GROUND), Some(BOX)) | (Some(BOX), Some(GROUND)) => {
                    let bc = box_c.expect("a box pair");
                    let (f, _, wp, w) = pair_wrench_in(&self.physics, dt, pair, bc);
                    box_ground = (f, if w > 0.0 { wp / w } else { nan });
                    continue;
                }
                (Some(t), None) => (t, b, owner_b),
                (None, Some(t)) => (t, a, owner_a),
                _ => continue,
            };
            let Some((r, slot)) = robot_owner else { continue };
            let rig = &mut self.robots[r];
            let is_sphere = slot >= rig.parts.len();
            // For a part on the box the table holds the force on the box (`robot_box_force`).
            let on = if t == BOX && !is_sphere { box_c.expect("a box pair") } else { robot_c };
            let (f, tq, _, _) = pair_wrench_in(&self.physics, dt, pair, on);
            rig.table[slot][t] = Some((f, tq));
        }
        self.scene.box_ground = box_ground;
        if touching {
            let c = &mut self.scene.robot_contact;
            c.0 += 1;
            c.1 = c.1.max(robot_contact);
        }
        for rig in &mut self.robots {
            let mut c = Contacts { ground_force: box_ground.0, ..Contacts::default() };
            if box_c.is_some() {
                c.ground_point = box_ground.1;
            }
            sum_contact_table(&rig.table, rig.parts.len(), rig.spheres.is_some(), &mut c);
            rig.contacts = c;
        }
    }
}

/// Force (world) on collider `on` (one of the pair's two) from the pair's contacts, its
/// torque about `on`'s centre, and the force-weighted contact points (Σ |f| p, Σ |f|).
fn pair_wrench_in(
    world: &PhysicsWorld,
    dt: f64,
    pair: &ContactPair,
    on: ColliderHandle,
) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>, f64) {
    let mut f = Vector::ZERO;
    let mut torque_about_on = Vector::ZERO;
    let mut wp = Vector::ZERO;
    let mut w = 0.0;
    let sign = if pair.collider1 == on { 1.0 } else { -1.0 };
    let c_on = &world.colliders[on];
    let centre = c_on.position().translation;
    for m in pair.solver_manifolds() {
        let dir1 = -m.data.normal;
        let t1 = dir1.orthonormal_vector();
        let t2 = dir1.cross(t1);
        for sc in &m.data.solver_contacts {
            let pt = &m.points[sc.contact_indices()[0] as usize];
            let fc = (dir1 * (pt.data.impulse / dt)
                + (t1 * pt.data.tangent_impulse.x + t2 * pt.data.tangent_impulse.y) / dt)
                * sign;
            let (p1, p2) = m.data.solver_contact_world_points(sc, &world.bodies);
            let point = (p1 + p2) * 0.5;
            f += fc;
            torque_about_on += (point - centre).cross(fc);
            let mag = fc.length();
            wp += point * mag;
            w += mag;
        }
    }
    (to_n(f), to_n(torque_about_on), to_n(wp), w)
}
