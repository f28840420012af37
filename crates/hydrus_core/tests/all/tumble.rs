//! The tumble planner against closed forms: the CoG-over-edge angles, the force the grasp
//! holds about each pivot edge, the free fall after the release (against an integration of
//! the rigid box), the release as the last clear angle, the refusal naming the phase and the
//! limit, and the sequence's poses.

use hydrus_core::model::RobotModel;
use hydrus_core::params::{BoxParams, RobotParams};
use hydrus_core::planning::approach::BoxPose;
use hydrus_core::planning::grasp_config::mission_grasp;
use hydrus_core::planning::tumble::{
    Regime, TumbleGoal, TumbleParams, box_point_world, edge_world, free_fall, plan_sequence,
    plan_tumble, tip_angles,
};
use hydrus_core::planning::{PlanOptions, plan_pivot};

fn setup(b: &BoxParams) -> (RobotModel, Vec<f64>, PlanOptions) {
    let robot = RobotParams::default();
    let opts = PlanOptions { squeeze_safety: 3.0, ..PlanOptions::new(&robot, b).unwrap() };
    let plan = plan_pivot(b, &opts).unwrap();
    let q = mission_grasp(&robot, b, &plan).unwrap();
    (RobotModel::new(robot).unwrap(), q, opts)
}

/// The CoG is above e₀ at atan(L/H) and above e₁ at π − atan(L/H), for two boxes: the box
/// geometry (the CoG's and the edges' world positions) agrees with the closed form.
#[test]
fn the_cog_is_over_each_edge_at_its_closed_form_angle() {
    let paper = BoxParams::paper();
    let squat = BoxParams { length: 0.6, height: 0.3, ..paper.clone() };
    for b in [paper, squat] {
        let (up, over) = tip_angles(&b);
        let closed = (b.length / b.height).atan();
        assert!(
            (up - closed).abs() < 1e-12 && (over - (std::f64::consts::PI - closed)).abs() < 1e-12
        );
        // The paper box: 90° − atan(0.26 / 1.08) = 76.46°.
        let com = [b.length / 2.0, b.height / 2.0];
        let at_up = box_point_world(&b, com, up);
        let at_over = box_point_world(&b, com, over);
        assert!(at_up[0].abs() < 1e-12, "{at_up:?}");
        assert!((at_over[0] - edge_world(&b, 1)[0]).abs() < 1e-12, "{at_over:?}");
        // A degree either side the CoG is on the two sides of the edge.
        let d = 1f64.to_radians();
        assert!(box_point_world(&b, com, up - d)[0] > 0.0);
        assert!(box_point_world(&b, com, up + d)[0] < 0.0);
    }
    let (up, over) = tip_angles(&BoxParams::paper());
    assert!((up.to_degrees() - 76.464).abs() < 1e-3 && (over.to_degrees() - 103.536).abs() < 1e-3);
}

/// At every step the grasp force's component across its lever arm about the active edge is
/// the closed form `M / |r|` with `M = m g (L/2 cos θ ∓ H/2 sin θ)` (− about e₀, + about e₁),
/// the ground force closes the balance, and the regime is the sign of M: lift, hold back, push,
/// hold back, changing at the CoG-over-edge angles.
#[test]
fn the_plan_holds_the_closed_form_moment_about_each_edge() {
    let b = BoxParams::paper();
    let (model, q, opts) = setup(&b);
    let plan = plan_tumble(&model, &b, &q, &opts, &TumbleParams::default()).unwrap();
    let mg = b.mass * opts.gravity;
    let (up, over) = tip_angles(&b);
    let mut seen = Vec::new();
    for k in 0..plan.angle.len() {
        let (th, e) = (plan.angle[k], plan.edge[k]);
        let sign = if e == 0 { -1.0 } else { 1.0 };
        let m = mg * (b.length / 2.0 * th.cos() + sign * b.height / 2.0 * th.sin());
        assert!((plan.edge_moment[k] - m).abs() < 1e-9, "step {k}");
        let ew = edge_world(&b, e);
        let r = [plan.grasp_point[k][0] - ew[0], plan.grasp_point[k][1] - ew[1]];
        let f = plan.grasp_force[k];
        let across = (r[0] * f[1] - r[1] * f[0]) / r[0].hypot(r[1]);
        assert!((across - m / r[0].hypot(r[1])).abs() < 1e-8, "step {k}: {across} vs {m}");
        let g = plan.ground_force[k];
        assert!((f[0] + g[0]).abs() < 1e-9 && (f[1] + g[1] - mg).abs() < 1e-9);
        // Within the ground's cone (μ = 0.5) at the edge.
        assert!(g[0].abs() <= b.mu * g[1] + 1e-9, "step {k}: {g:?}");
        let expect = match (m >= 0.0, e) {
            (false, _) => Regime::HoldBack,
            (true, 0) => Regime::Lift,
            (true, _) => Regime::Push,
        };
        assert_eq!(plan.regime[k], expect);
        if seen.last() != Some(&(expect, e)) {
            seen.push((expect, e));
            // Each change of regime within a step of its closed-form angle.
            let at = match (expect, e) {
                (Regime::HoldBack, 0) => Some(up),
                (Regime::HoldBack, 1) => Some(over),
                _ => None,
            };
            if let Some(a) = at {
                assert!((th - a).abs() <= opts.step_deg.to_radians(), "{} vs {}", th, a);
            }
        }
    }
    let order =
        [(Regime::Lift, 0), (Regime::HoldBack, 0), (Regime::Push, 1), (Regime::HoldBack, 1)];
    assert_eq!(seen, order);
    // 90° once on each edge.
    let at_90 = plan.angle.iter().filter(|a| (**a - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    assert_eq!(at_90.count(), 2);
}

/// The fall after a release: the closed form `ω = √(2 m g Δz_g / I_e)` agrees with an RK4
/// integration of the box turning about e₁ from rest, and a later release lands slower.
#[test]
fn a_later_release_drops_the_box_slower_as_the_free_fall_says() {
    let b = BoxParams::paper();
    let g = 9.81;
    let inertia = b.mass * (b.length.powi(2) + b.height.powi(2)) / 3.0;
    let integrate = |theta0: f64| {
        // θ̈ I_e = m g (p_g − e₁)_x about the edge (gravity turns it on past e₁).
        let acc = |th: f64| {
            let x = b.length / 2.0 * th.cos() + b.height / 2.0 * th.sin();
            -b.mass * g * x / inertia
        };
        let (mut th, mut w, h) = (theta0, 0.0f64, 1e-5);
        while th < std::f64::consts::PI {
            let (k1t, k1w) = (w, acc(th));
            let (k2t, k2w) = (w + h / 2.0 * k1w, acc(th + h / 2.0 * k1t));
            let (k3t, k3w) = (w + h / 2.0 * k2w, acc(th + h / 2.0 * k2t));
            let (k4t, k4w) = (w + h * k3w, acc(th + h * k3t));
            th += h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t);
            w += h / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w);
        }
        w
    };
    let mut last = f64::INFINITY;
    for deg in [150.0, 160.0, 165.0, 170.0, 175.0] {
        let drop = free_fall(&b, g, f64::to_radians(deg));
        let w = integrate(f64::to_radians(deg));
        assert!((drop.angular_speed - w).abs() < 2e-3 * w, "{deg}°: {} vs {w}", drop.angular_speed);
        assert!(drop.angular_speed < last, "{deg}°");
        assert!((drop.end_speed - drop.angular_speed * b.length).abs() < 1e-12);
        last = drop.angular_speed;
    }
    assert_eq!(free_fall(&b, g, std::f64::consts::PI).angular_speed, 0.0);
}

/// The paper box: the robot's body is beyond the grasped end, so past the switch it is over the
/// box; the grasp opens at the last sampled angle that keeps `release_margin`, and the drop is
/// the closed form's.
#[test]
fn the_release_is_the_last_angle_that_keeps_the_clearance() {
    let b = BoxParams::paper();
    let (model, q, opts) = setup(&b);
    let p = TumbleParams::default();
    let plan = plan_tumble(&model, &b, &q, &opts, &p).unwrap();
    assert!(!plan.lands_grasped);
    assert!(plan.release_limit.contains("parts"), "{}", plan.release_limit);
    let (_, over) = tip_angles(&b);
    assert!(plan.release_angle > over && plan.release_angle < std::f64::consts::PI);
    let at = |a: f64| {
        plan.clearance.iter().min_by(|x, y| (x[0] - a).abs().total_cmp(&(y[0] - a).abs())).unwrap()
            [1]
    };
    let step = p.clearance_step_deg.to_radians();
    assert!(at(plan.release_angle) >= p.release_margin);
    assert!(at(plan.release_angle + step) < p.release_margin);
    // Every sample up to the release keeps it.
    assert!(
        plan.clearance
            .iter()
            .filter(|c| c[0] <= plan.release_angle)
            .all(|c| c[1] >= p.release_margin)
    );
    let drop = free_fall(&b, opts.gravity, plan.release_angle);
    assert!((plan.drop.angular_speed - drop.angular_speed).abs() < 1e-12);
    assert_eq!(*plan.angle.last().unwrap(), plan.release_angle);
    // One tumble moves the box L + H.
    assert!((plan.displacement - 1.34).abs() < 1e-12);
}

/// A tumble the robot cannot fly is refused before anything flies, naming the phase and the
/// limit: a clearance the robot's parts cannot keep past the switch before the CoG is over e₁
/// (released there the box falls back); a drop faster than allowed; a tilt that leaves the lowering's hold-back no room binds the plan
/// (it leans on the vertical force instead) but never past the limit.
#[test]
fn a_tumble_the_robot_cannot_fly_is_refused_naming_the_phase() {
    let b = BoxParams::paper();
    let (model, q, opts) = setup(&b);
    let p = TumbleParams { release_margin: 0.2, ..TumbleParams::default() };
    let err = plan_tumble(&model, &b, &q, &opts, &p).unwrap_err().to_string();
    assert!(err.contains("tumble over phase") && err.contains("before the box's CoG"), "{err}");
    // A drop faster than allowed.
    let p = TumbleParams { max_drop_rate: 1.0, ..TumbleParams::default() };
    let err = plan_tumble(&model, &b, &q, &opts, &p).unwrap_err().to_string();
    assert!(err.contains("tumble release") && err.contains("max_drop_rate"), "{err}");
    let tight = TumbleParams { tilt_limit_deg: 2.5, ..TumbleParams::default() };
    let plan = plan_tumble(&model, &b, &q, &opts, &tight).unwrap();
    let free = plan_tumble(&model, &b, &q, &opts, &TumbleParams::default()).unwrap();
    let peak =
        |p: &hydrus_core::planning::tumble::TumblePlan| p.tilt.iter().copied().fold(0.0, f64::max);
    assert!(peak(&free).to_degrees() > 2.5 && peak(&plan).to_degrees() <= 2.5 + 1e-9);
    // Each rotor within its limits at every step: a 2 kg box at the paper box's grasp needs
    // more than thrust_max of the outer rotor lifting the far end, though the thrust disc (the
    // sum) holds.
    let heavy = BoxParams { mass: 2.0, ..b.clone() };
    let o = PlanOptions {
        squeeze_safety: 3.0,
        ..PlanOptions::new(&RobotParams::default(), &heavy).unwrap()
    };
    let err =
        plan_tumble(&model, &heavy, &q, &o, &TumbleParams::default()).unwrap_err().to_string();
    assert!(err.contains("tumble up phase: rotor") && err.contains("outside"), "{err}");
    let loose = TumbleParams { rotor_margin: 0.0, thrust_margin: 0.0, ..TumbleParams::default() };
    let err = plan_tumble(&model, &heavy, &q, &o, &loose).unwrap_err().to_string();
    assert!(err.contains("rotor"), "{err}");
    let bad = TumbleParams { tilt_limit_deg: f64::NAN, ..TumbleParams::default() };
    let err = plan_tumble(&model, &b, &q, &opts, &bad).unwrap_err().to_string();
    assert!(err.contains("tilt_limit_deg"), "{err}");
}

/// The sequence planner: the tumbles and a stand-up whose displacement is closest to the goal,
/// each tumble `L + H` towards the near end, the stand-up `(L + H) / 2`.
#[test]
fn the_sequence_reaches_the_goal_in_tumbles_of_l_plus_h() {
    let b = BoxParams::paper();
    let start = BoxPose { x: 0.54, y: 0.2, yaw: 0.0, upright: false };
    let s = plan_sequence(&b, start, TumbleGoal::Distance(3.0)).unwrap();
    assert_eq!((s.tumbles, s.stand_up), (2, false));
    assert!((s.final_pose.x - (0.54 - 2.68)).abs() < 1e-12 && s.final_pose.y == 0.2);
    assert!((s.goal_error - 0.32).abs() < 1e-12);
    assert_eq!(s.steps[1].pivot, [0.54 - 0.54 - 1.34, 0.2]);
    let s = plan_sequence(&b, start, TumbleGoal::Distance(2.1)).unwrap();
    assert_eq!((s.tumbles, s.stand_up), (1, true));
    assert!(s.final_pose.upright && (s.displacement - 2.01).abs() < 1e-12);
    // Turned: the travel runs along the box's axis towards its near end.
    let turned = BoxPose { yaw: std::f64::consts::FRAC_PI_2, ..start };
    let s = plan_sequence(&b, turned, TumbleGoal::Tumbles(1)).unwrap();
    assert!((s.final_pose.y - (0.2 - 1.34)).abs() < 1e-12 && (s.final_pose.x - 0.54).abs() < 1e-12);
    for (goal, field) in [
        (TumbleGoal::Distance(-1.0), "distance"),
        (TumbleGoal::Distance(f64::NAN), "distance"),
        (TumbleGoal::Tumbles(51), "tumbles"),
    ] {
        let err = plan_sequence(&b, start, goal).unwrap_err().to_string();
        assert!(err.contains(field), "{err}");
    }
    let up = BoxPose { upright: true, ..start };
    let err = plan_sequence(&b, up, TumbleGoal::Tumbles(1)).unwrap_err().to_string();
    assert!(err.contains("start.upright"), "{err}");
}

/// With the lift band the grasp carries `lift_share` of the weight at 90°: both 90° rows hold
/// their edge's moment with `f_z = share m g`, so the step between them is the closed form
/// `H / (L − d) (1 − share) m g`, against `H / (L − d) (m g − f_z)` of the plan's own `f_z`.
#[test]
fn the_lift_band_shrinks_the_step_at_the_switch_as_the_statics_say() {
    let b = BoxParams::paper();
    let (model, q, opts) = setup(&b);
    let mg = b.mass * opts.gravity;
    let lever = b.height / (b.length - b.grasp_from_end);
    let at_90 = |p: &hydrus_core::planning::tumble::TumblePlan| {
        let k: Vec<usize> = (0..p.angle.len())
            .filter(|&k| (p.angle[k] - std::f64::consts::FRAC_PI_2).abs() < 1e-12)
            .collect();
        (p.grasp_force[k[0]], p.grasp_force[k[1]])
    };
    let plain = plan_tumble(&model, &b, &q, &opts, &TumbleParams::default()).unwrap();
    let (a, c) = at_90(&plain);
    assert!(((a[0] - c[0]) - lever * (mg - (a[1] + c[1]) / 2.0)).abs() < 0.05, "{a:?} {c:?}");
    let share = 0.6;
    let p = TumbleParams { lift_band_deg: 6.0, lift_share: share, ..TumbleParams::default() };
    let lifted = plan_tumble(&model, &b, &q, &opts, &p).unwrap();
    let (a, c) = at_90(&lifted);
    assert!((a[1] - share * mg).abs() < 1e-9 && (c[1] - share * mg).abs() < 1e-9);
    assert!(((a[0] - c[0]) - lever * (1.0 - share) * mg).abs() < 1e-9, "{a:?} {c:?}");
    // Every step still balances its edge's moment.
    for k in 0..lifted.angle.len() {
        let ew = edge_world(&b, lifted.edge[k]);
        let r = [lifted.grasp_point[k][0] - ew[0], lifted.grasp_point[k][1] - ew[1]];
        let f = lifted.grasp_force[k];
        assert!((r[0] * f[1] - r[1] * f[0] - lifted.edge_moment[k]).abs() < 1e-8, "step {k}");
    }
    // Too much of the weight: a rotor leaves its limits, refused naming it.
    let p = TumbleParams { lift_band_deg: 6.0, lift_share: 0.95, ..TumbleParams::default() };
    let err = plan_tumble(&model, &b, &q, &opts, &p).unwrap_err().to_string();
    assert!(err.contains("rotor"), "{err}");
}
