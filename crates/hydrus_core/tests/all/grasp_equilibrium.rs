//! The optimizer's grasp is a physical grasp: both spheres sit on the box's side faces at the
//! grasp point (D = 0), and under the planned load the robot is in quasi-static equilibrium —
//! the hover thrust of every candidate carries the robot's weight plus the lift it gives the
//! box, and the thrust, the end-effector forces and gravity have no roll or pitch moment about
//! the CoG. Checked by summing forces and moments in the root frame, independently of the
//! allocation algebra.

use approx::assert_abs_diff_eq;
use hydrus_core::planning::grasp_config::{
    GraspLoad, GraspOptions, GraspReason, optimize_grasp, separation,
};
use hydrus_core::planning::{PlanOptions, plan_pivot};
use hydrus_core::{BoxParams, RobotModel, RobotParams};
use nalgebra::Vector3;

#[test]
fn every_feasible_candidate_is_in_equilibrium_under_the_worst_load() {
    let model = RobotModel::new(RobotParams::default()).unwrap();
    let b = BoxParams::paper();
    let plan = plan_pivot(&b, &PlanOptions::new(&RobotParams::default(), &b).unwrap()).unwrap();
    let load = GraspLoad::worst(&plan).unwrap();
    let opts = GraspOptions { resolution_deg: 1.0, ..Default::default() };
    let r = optimize_grasp(&model, &b, &[load], &opts).unwrap();
    let c = &r.candidates;
    let g = model.params().gravity;
    let mut checked = 0;
    for k in 0..c.len() {
        if c.reason[k].is_some() {
            continue;
        }
        let q = c.q_of(k);
        assert_abs_diff_eq!(separation(&model, q), b.width + 0.06, epsilon = 1e-9);
        let cfg = model.at(q, Vector3::zeros(), Vector3::zeros()).unwrap();
        let pos = cfg.ee_positions.unwrap();
        // Grasp frame: u along the sphere line, e along the box axis away from the box.
        let u = (pos[0] - pos[1]).normalize();
        let mut e = Vector3::new(-u.y, u.x, 0.0);
        let mid = (pos[0] + pos[1]) / 2.0;
        if (cfg.cog - mid).dot(&e) < 0.0 {
            e = -e;
        }
        assert!((cfg.cog - mid).dot(&e) > 0.0, "the robot is on the far side");
        let [fx, fz] = load.grasp_force;
        let base = e * (-fx / 2.0) + Vector3::new(0.0, 0.0, -fz / 2.0);
        let forces = [base + u * load.squeeze_force, base - u * load.squeeze_force];
        let thrust = &c.hover_thrust[k * 4..k * 4 + 4];
        // Vertical force balance (eq. 3): Σ F = M g − f_ext,z = M g + f_R,z.
        assert_abs_diff_eq!(thrust.iter().sum::<f64>(), cfg.total_mass * g + fz, epsilon = 1e-9);
        // Roll and pitch moments about the CoG vanish (the yaw moment is the drag's job).
        let mut m = Vector3::zeros();
        for (i, f) in thrust.iter().enumerate() {
            m += (cfg.rotor_positions_root[i] - cfg.cog).cross(&Vector3::new(0.0, 0.0, *f));
        }
        for (p, f) in pos.iter().zip(&forces) {
            m += (p - cfg.cog).cross(f);
        }
        assert_abs_diff_eq!(m.x, 0.0, epsilon = 1e-9);
        assert_abs_diff_eq!(m.y, 0.0, epsilon = 1e-9);
        // The squeeze is internal: it changes no net force.
        assert_abs_diff_eq!((forces[0] + forces[1] - base * 2.0).norm(), 0.0, epsilon = 1e-12);
        checked += 1;
    }
    assert!(checked > 10, "{checked} feasible candidates");
    assert!(c.reason.contains(&Some(GraspReason::JointLimit)));
}
