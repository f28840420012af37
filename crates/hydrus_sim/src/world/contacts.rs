//! Contact-force readout: the forces of the last physics step on the end-effector spheres, the
//! box and the robot, summed from the solver's contact impulses.

use nalgebra::Vector3;
use rapier3d_f64::prelude::*;
use rapier3d_f64::utils::OrthonormalBasis;

use super::SimWorld;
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
/// then the two end-effector spheres; column 0 the ground, 1 the box, further columns other
/// partners): every wrench on each sphere (when the robot has them), the parts' force on the
/// box, and every row's ground force.
pub(super) fn sum_contact_table<const N: usize>(
    table: &[[Option<PairWrench>; N]],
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
        if let Some((f, _)) = row[1] {
            c.robot_box_force += f;
        }
    }
    for row in &table[..np + 2] {
        if let Some((f, _)) = row[0] {
            c.robot_ground_force += f;
        }
    }
}

impl SimWorld {
    /// Force (world) on collider `on` (one of the pair's two) from the pair's contacts, its
    /// torque about `on`'s centre, and the force-weighted contact points (Σ |f| p, Σ |f|).
    fn pair_wrench(
        &self,
        pair: &ContactPair,
        on: ColliderHandle,
    ) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>, f64) {
        pair_wrench_in(&self.world, self.params.dt, pair, on)
    }

    /// Contacts-readout stage: reads the contact forces of the last step in one pass over the narrow phase's touching
    /// pairs (a dozen), instead of one pair lookup per collider combination (~30). The sums run
    /// in the fixed order of the parts (ground, box, payload for a sphere; `robot_parts`, then
    /// the spheres, for the ground force), not the contact graph's order, and a pair without
    /// solver contacts contributes exactly zero either way, so the readout is bit-identical to
    /// summing over every combination.
    pub(super) fn read_contacts(&mut self) {
        let mut c = Contacts::default();
        let ground = self.ground;
        let box_c = self.box_handles.map(|(_, c)| c);
        let payload_c = self.payload.as_ref().map(|p| p.collider);
        let np = self.robot_parts.len();
        // Per robot collider (parts, then the two spheres): the wrench on it from the ground,
        // the box and the payload (index 0, 1, 2), or, for the box column of a part, the force
        // on the box.
        let mut table = std::mem::take(&mut self.contact_table);
        table.clear();
        table.resize(np + 2, [None; 3]);
        if box_c.is_some() {
            // No box–ground contact: no pivot point.
            c.ground_point = Vector3::new(f64::NAN, f64::NAN, f64::NAN);
        }
        for pair in self.world.narrow_phase.contact_pairs() {
            if !pair.has_any_active_contact() {
                continue;
            }
            let (a, b) = (pair.collider1, pair.collider2);
            let target = |h: ColliderHandle| {
                if h == ground {
                    Some(0)
                } else if Some(h) == box_c {
                    Some(1)
                } else if Some(h) == payload_c {
                    Some(2)
                } else {
                    None
                }
            };
            let (t, robot) = match (target(a), target(b)) {
                (Some(0), Some(1)) | (Some(1), Some(0)) => {
                    let bc = box_c.expect("a box pair");
                    let (f, _, wp, w) = self.pair_wrench(pair, bc);
                    c.ground_force = f;
                    c.ground_point =
                        if w > 0.0 { wp / w } else { Vector3::new(f64::NAN, f64::NAN, f64::NAN) };
                    continue;
                }
                (Some(t), None) => (t, b),
                (None, Some(t)) => (t, a),
                _ => continue,
            };
            let Some(slot) = self.collider_slot(robot) else { continue };
            let is_sphere = slot >= np;
            let (f, tq, _, _) = if t == 1 && !is_sphere {
                // `robot_box_force` is the force on the box.
                self.pair_wrench(pair, box_c.expect("a box pair"))
            } else {
                self.pair_wrench(pair, robot)
            };
            table[slot][t] = Some((f, tq));
        }
        sum_contact_table(&table, np, self.spheres.is_some(), &mut c);
        self.contact_table = table;
        self.contacts = c;
    }

    /// Index of a robot collider in `robot_parts`, or `robot_parts.len() + k` for sphere `k`.
    fn collider_slot(&self, h: ColliderHandle) -> Option<usize> {
        if let Some(s) = self.spheres
            && let Some(k) = s.iter().position(|x| *x == h)
        {
            return Some(self.robot_parts.len() + k);
        }
        self.robot_parts.iter().position(|x| *x == h)
    }

    /// Contact forces of the last step.
    pub fn contacts(&self) -> &Contacts {
        &self.contacts
    }
}

/// Force (world) on collider `on` (one of the pair's two) from the pair's contacts, its
/// torque about `on`'s centre, and the force-weighted contact points (Σ |f| p, Σ |f|).
pub(super) fn pair_wrench_in(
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
