//! The k-contact force plan: k = 1 is the single plan to the bit, k = 2 agrees with an
//! independent brute-force solve of the same QP, every step balances the box, and robots share a
//! box too heavy for one within their envelopes.

use hydrus_core::planning::{
    ForceLimit, GraspContact, MultiPlan, MultiPlanOptions, PivotContact, PlanOptions, PlanSolver,
    PlannerWeights, WarmStart, plan_pivot, plan_pivot_multi,
};
use hydrus_core::{BoxParams, HydrusError, RobotParams};
use nalgebra::{DMatrix, DVector};

fn base(b: &BoxParams) -> PlanOptions {
    PlanOptions::new(&RobotParams::default(), b).unwrap()
}

fn single_grasp(b: &BoxParams, o: &PlanOptions) -> GraspContact {
    GraspContact::at([b.length - o.grasp_from_end, b.height / 2.0])
}

/// k = 1 on the ground with no limits: every number of every step is the single plan's, with
/// both solvers, over options that move the active set (μ, margins, normal demand, warm start,
/// off-diagonal weights, step).
#[test]
fn one_contact_is_the_single_plan_bit_for_bit() {
    let cases = [
        (0.5, 0.0, 0.0, WarmStart::Zero, 10.0, 1.0),
        (0.3, 0.0, 0.0, WarmStart::Solve, 1.0, 0.5),
        (0.8, 0.5, 0.0, WarmStart::Zero, 50.0, 2.0),
        (0.5, 1.0, 0.0, WarmStart::Zero, 0.0, 1.0),
        (0.5, 0.0, 5.5, WarmStart::Zero, 10.0, 1.0),
        (0.02, 0.0, 0.0, WarmStart::Solve, 10.0, 1.0),
    ];
    let mut skipped = Vec::new();
    for solver in [PlanSolver::Clarabel, PlanSolver::Exact] {
        for (mu, margin, normal, warm, wd, step) in cases {
            let b = BoxParams { mu, ..BoxParams::paper() };
            let o = PlanOptions {
                min_margin: margin,
                min_normal: normal,
                warm_start: warm,
                step_deg: step,
                solver,
                weights: PlannerWeights {
                    w_delta: [[wd, 0.2 * wd], [0.2 * wd, 1.5 * wd]],
                    ..Default::default()
                },
                ..base(&b)
            };
            let single = plan_pivot(&b, &o);
            let multi = plan_pivot_multi(
                &b,
                &[single_grasp(&b, &o)],
                &PivotContact::Ground,
                &MultiPlanOptions::new(o.clone()),
            );
            let (s, m) = match (single, multi) {
                (Ok(s), Ok(m)) => (s, m),
                (Err(_), Err(HydrusError::Infeasible(_))) => {
                    skipped.push((mu, margin, normal, solver));
                    continue;
                }
                (s, m) => panic!("μ {mu} {solver:?}: {:?} vs {:?}", s.err(), m.err()),
            };
            assert_eq!(s.angle, m.angle);
            for k in 0..s.angle.len() {
                let at = format!("μ {mu} {solver:?} step {k}");
                assert_eq!(s.grasp_force[k], m.grasp_force[k][0], "{at}");
                assert_eq!(s.ground_force[k], m.pivot_force[k], "{at}");
                assert_eq!(s.friction_residual[k], m.friction_residual[k], "{at}");
                assert_eq!(s.squeeze_force[k], m.squeeze_force[k][0], "{at}");
                assert_eq!(s.grasp_point[k], m.grasp_point[k][0], "{at}");
                assert_eq!(s.box_com[k], m.box_com[k], "{at}");
                assert_eq!(s.iterations[k], m.iterations[k], "{at}");
                assert_eq!(s.status[k], m.status[k], "{at}");
            }
        }
    }
    // Both refuse exactly the two infeasible cases (a 5.5 N normal demand the ground cannot
    // meet, μ = 0.02 too slippery), with each solver; the other 8 were compared step by step.
    let refused = |solver| [(0.5, 0.0, 5.5, solver), (0.02, 0.0, 0.0, solver)];
    let expected: Vec<_> =
        refused(PlanSolver::Clarabel).into_iter().chain(refused(PlanSolver::Exact)).collect();
    assert_eq!(skipped, expected);
}

/// The same QP written without substitution: variables (f_1 … f_k, f_p, ε), the force and
/// moment balance as three equalities, every inequality as `g · x ≤ h`, and the load-sharing
/// term as `w_s |L x + l₀|²` with L the explicit utilisation-minus-mean map.
struct Independent {
    h: DMatrix<f64>,
    g: DVector<f64>,
    eq: Vec<(Vec<f64>, f64)>,
    ineq: Vec<(Vec<f64>, f64)>,
    nv: usize,
}

fn cross(a: [f64; 2], f: [f64; 2]) -> f64 {
    a[0] * f[1] - a[1] * f[0]
}

fn rot(p: [f64; 2], th: f64) -> [f64; 2] {
    let (s, c) = th.sin_cos();
    [p[0] * c - p[1] * s, p[0] * s + p[1] * c]
}

#[allow(clippy::too_many_arguments)]
fn independent(
    b: &BoxParams,
    contacts: &[GraspContact],
    pivot: &PivotContact,
    o: &MultiPlanOptions,
    theta: f64,
    prev: &[[f64; 2]],
) -> Independent {
    let po = &o.base;
    let k = contacts.len();
    let nv = 2 * k + 3;
    let (fp, e) = (2 * k, 2 * k + 2);
    let mg = b.mass * po.gravity;
    let w = &po.weights;
    let mut h = DMatrix::zeros(nv, nv);
    let mut g = DVector::zeros(nv);
    for (i, f) in prev.iter().enumerate() {
        for r in 0..2 {
            for c in 0..2 {
                h[(2 * i + r, 2 * i + c)] += 2.0 * (w.w_r[r][c] + w.w_delta[r][c]);
                g[2 * i + r] -= 2.0 * w.w_delta[r][c] * f[c];
            }
        }
    }
    g[e] = -w.v_eps;
    let lim: Vec<(usize, ForceLimit)> =
        contacts.iter().enumerate().filter_map(|(i, c)| c.limit.map(|l| (i, l))).collect();
    if lim.len() >= 2 {
        let n = lim.len() as f64;
        let mut l = DMatrix::zeros(2 * lim.len(), nv);
        let mut l0 = DVector::zeros(2 * lim.len());
        for (a, _) in lim.iter().enumerate() {
            for (j, lj) in &lim {
                let wgt = if lim[a].0 == *j { 1.0 - 1.0 / n } else { -1.0 / n };
                for d in 0..2 {
                    l[(2 * a + d, 2 * j + d)] += wgt / lj.radius;
                    l0[2 * a + d] -= wgt * lj.center[d] / lj.radius;
                }
            }
        }
        let r_mean = lim.iter().map(|(_, l)| l.radius).sum::<f64>() / n;
        let ws = o.share_weight * r_mean * r_mean;
        h += 2.0 * ws * l.transpose() * &l;
        g += 2.0 * ws * l.transpose() * l0;
    }
    let m: Vec<[f64; 2]> = (0..o.polygon_sides)
        .map(|j| {
            let a = std::f64::consts::TAU * j as f64 / o.polygon_sides as f64;
            [a.cos(), a.sin()]
        })
        .collect();
    let inr = (std::f64::consts::PI / o.polygon_sides as f64).cos();
    let mut eq = Vec::new();
    let mut ineq = Vec::new();
    for d in 0..2 {
        let mut a = vec![0.0; nv];
        for i in 0..=k {
            a[2 * i + d] = 1.0;
        }
        if matches!(pivot, PivotContact::None) {
            a[fp + d] = 0.0;
            ineq.push((
                {
                    let mut z = vec![0.0; nv];
                    z[fp + d] = 1.0;
                    z
                },
                0.0,
            ));
            ineq.push((
                {
                    let mut z = vec![0.0; nv];
                    z[fp + d] = -1.0;
                    z
                },
                0.0,
            ));
        }
        eq.push((a, if d == 1 { mg } else { 0.0 }));
    }
    let mut a = vec![0.0; nv];
    let pp = match pivot {
        PivotContact::Grasp(gc) => rot(gc.point, theta),
        _ => [0.0, 0.0],
    };
    for (i, c) in contacts.iter().enumerate() {
        let p = rot(c.point, theta);
        a[2 * i] = -p[1];
        a[2 * i + 1] = p[0];
    }
    a[fp] = -pp[1];
    a[fp + 1] = pp[0];
    eq.push((a, cross(rot([b.length / 2.0, b.height / 2.0], theta), [0.0, mg])));
    let unit = |pairs: &[(usize, f64)]| {
        let mut z = vec![0.0; nv];
        for &(i, v) in pairs {
            z[i] += v;
        }
        z
    };
    let mut eps_rows = 0;
    ineq.push((unit(&[(e, -1.0)]), -po.min_margin));
    let mut disc = |ineq: &mut Vec<(Vec<f64>, f64)>, at: usize, c: &GraspContact| {
        if let Some(l) = c.limit {
            for n in &m {
                let off = n[0] * l.center[0] + n[1] * l.center[1];
                ineq.push((unit(&[(at, n[0]), (at + 1, n[1])]), l.radius * inr + off));
            }
        }
        if let Some(nmax) = c.squeeze_max {
            for n in &m {
                let r = 2.0 * po.mu_ee * nmax * inr;
                ineq.push((unit(&[(at, n[0]), (at + 1, n[1]), (e, 1.0)]), r));
            }
            eps_rows += 1;
        }
    };
    for (i, c) in contacts.iter().enumerate() {
        disc(&mut ineq, 2 * i, c);
    }
    match pivot {
        PivotContact::Ground => {
            let mu = po.mu;
            ineq.push((unit(&[(fp, 1.0), (fp + 1, -mu), (e, 1.0)]), 0.0));
            ineq.push((unit(&[(fp, -1.0), (fp + 1, -mu), (e, 1.0)]), 0.0));
            ineq.push((unit(&[(fp + 1, -1.0)]), -po.min_normal));
            eps_rows += 1;
        }
        PivotContact::Grasp(gc) => disc(&mut ineq, fp, gc),
        PivotContact::None => {}
    }
    if eps_rows == 0 {
        ineq.push((unit(&[(e, 1.0)]), po.min_margin));
    }
    Independent { h, g, eq, ineq, nv }
}

/// Brute force: every set of at most `nv − #eq` active inequalities, each equality-constrained
/// QP solved by its KKT system; the cheapest primal-feasible stationary point is the optimum of
/// the convex QP (the optimum is stationary on some such set).
fn brute_force(p: &Independent) -> Vec<f64> {
    let free = p.nv - p.eq.len();
    let m = p.ineq.len();
    let mut best: Option<(f64, Vec<f64>)> = None;
    let mut set: Vec<usize> = Vec::new();
    fn rec(
        p: &Independent,
        start: usize,
        free: usize,
        m: usize,
        set: &mut Vec<usize>,
        best: &mut Option<(f64, Vec<f64>)>,
    ) {
        try_set(p, set, best);
        if set.len() == free {
            return;
        }
        for i in start..m {
            set.push(i);
            rec(p, i + 1, free, m, set, best);
            set.pop();
        }
    }
    rec(p, 0, free, m, &mut set, &mut best);
    best.expect("a feasible point").1
}

fn try_set(p: &Independent, set: &[usize], best: &mut Option<(f64, Vec<f64>)>) {
    let rows: Vec<&(Vec<f64>, f64)> = p.eq.iter().chain(set.iter().map(|&i| &p.ineq[i])).collect();
    let n = p.nv + rows.len();
    let mut k = DMatrix::zeros(n, n);
    let mut r = DVector::zeros(n);
    k.view_mut((0, 0), (p.nv, p.nv)).copy_from(&p.h);
    for c in 0..p.nv {
        r[c] = -p.g[c];
    }
    for (j, (a, bj)) in rows.iter().enumerate() {
        for c in 0..p.nv {
            k[(p.nv + j, c)] = a[c];
            k[(c, p.nv + j)] = a[c];
        }
        r[p.nv + j] = *bj;
    }
    let Some(sol) = k.lu().solve(&r) else { return };
    if !sol.iter().all(|v| v.is_finite() && v.abs() < 1e8) {
        return;
    }
    let x: Vec<f64> = sol.iter().take(p.nv).copied().collect();
    let feasible =
        p.ineq.iter().all(|(a, bi)| a.iter().zip(&x).map(|(u, v)| u * v).sum::<f64>() <= bi + 1e-9);
    if !feasible {
        return;
    }
    let xv = DVector::from_vec(x.clone());
    let cost = 0.5 * (xv.transpose() * &p.h * &xv)[0] + p.g.dot(&xv);
    if best.as_ref().is_none_or(|(c, _)| cost < *c - 1e-12) {
        *best = Some((cost, x));
    }
}

fn agree_with_brute_force(
    b: &BoxParams,
    contacts: &[GraspContact],
    pivot: &PivotContact,
    o: &MultiPlanOptions,
) -> MultiPlan {
    let plan = plan_pivot_multi(b, contacts, pivot, o).unwrap();
    let k = contacts.len();
    let mut prev = vec![[0.0; 2]; k];
    if o.base.warm_start == WarmStart::Solve {
        let mut first = o.clone();
        first.base.weights.w_delta = [[0.0; 2]; 2];
        let x = brute_force(&independent(b, contacts, pivot, &first, 0.0, &prev));
        prev = (0..k).map(|i| [x[2 * i], x[2 * i + 1]]).collect();
    }
    let mut bound = 0;
    for (s, &th) in plan.angle.iter().enumerate() {
        let x = brute_force(&independent(b, contacts, pivot, o, th, &prev));
        for i in 0..k {
            for d in 0..2 {
                let (a, e) = (plan.grasp_force[s][i][d], x[2 * i + d]);
                assert!((a - e).abs() <= 1e-6, "step {s} grasp {i}[{d}]: {a} vs {e}");
            }
            prev[i] = [x[2 * i], x[2 * i + 1]];
            bound += usize::from(plan.utilisation[s][i] > 0.9);
        }
        if !matches!(pivot, PivotContact::None) {
            for d in 0..2 {
                let (a, e) = (plan.pivot_force[s][d], x[2 * k + d]);
                assert!((a - e).abs() <= 1e-6, "step {s} pivot[{d}]: {a} vs {e}");
            }
        }
        let (a, e) = (plan.friction_residual[s], x[2 * k + 2]);
        assert!((a - e).abs() <= 1e-6, "step {s} ε: {a} vs {e}");
    }
    eprintln!("{bound} grasp-steps above 90 % of their envelope");
    plan
}

fn options(b: &BoxParams, step: f64, sides: usize) -> MultiPlanOptions {
    MultiPlanOptions {
        polygon_sides: sides,
        ..MultiPlanOptions::new(PlanOptions { step_deg: step, ..base(b) })
    }
}

/// Two robots of different envelopes at different grasp points on the ground, with the
/// envelopes and the sharing term active: every step agrees with the brute force to 1e-6 N.
#[test]
fn two_contacts_agree_with_an_independent_solve() {
    let b = BoxParams::paper();
    let contacts = [
        GraspContact {
            limit: Some(ForceLimit { center: [0.0, 0.0], radius: 3.0 }),
            ..GraspContact::at([b.length - 0.05, b.height / 2.0])
        },
        GraspContact {
            limit: Some(ForceLimit { center: [0.0, -0.5], radius: 5.0 }),
            ..GraspContact::at([b.length - 0.35, b.height])
        },
    ];
    let o = options(&b, 5.0, 8);
    agree_with_brute_force(&b, &contacts, &PivotContact::Ground, &o);
    // Without the sharing term, with warm start and a margin: the weaker envelope binds (its
    // polygon, inradius cos(π/8) = 0.924 of the disc, holds a step).
    let o = MultiPlanOptions {
        share_weight: 0.0,
        base: PlanOptions { warm_start: WarmStart::Solve, min_margin: 0.3, ..o.base.clone() },
        ..o
    };
    let plan = agree_with_brute_force(&b, &contacts, &PivotContact::Ground, &o);
    assert!(plan.utilisation.iter().any(|u| u[0] > 0.92), "{:?}", plan.utilisation);
}

/// Pivoting in the air: the pivot is robot A's grasp at the bottom edge, with A's envelope and
/// end-effector friction bounded by its squeeze; robot B turns the box.
#[test]
fn air_pivot_agrees_with_an_independent_solve() {
    let b = BoxParams::paper();
    let pivot = PivotContact::Grasp(GraspContact {
        limit: Some(ForceLimit::thrust(25.0, 40.0)),
        squeeze_max: Some(12.0),
        ..GraspContact::at([0.05, 0.0])
    });
    let grasp = [GraspContact {
        limit: Some(ForceLimit::thrust(25.0, 40.0)),
        ..GraspContact::at([b.length - 0.05, b.height / 2.0])
    }];
    let o = options(&b, 5.0, 8);
    let plan = agree_with_brute_force(&b, &grasp, &pivot, &o);
    // The pivot carries part of the weight (it is the ground's replacement) and its squeeze
    // stays below the limit.
    assert!(plan.pivot_force.iter().all(|f| f[1] > 0.0));
    assert!(plan.pivot_squeeze.iter().all(|&n| n <= 12.0 * 1.5));
}

fn assert_statics(b: &BoxParams, plan: &MultiPlan) {
    let mg = b.mass * RobotParams::default().gravity;
    for s in 0..plan.angle.len() {
        let mut f = plan.pivot_force[s];
        let mut m = cross(plan.pivot_point[s], plan.pivot_force[s]);
        for (p, fi) in plan.grasp_point[s].iter().zip(&plan.grasp_force[s]) {
            f = [f[0] + fi[0], f[1] + fi[1]];
            m += cross(*p, *fi);
        }
        assert!(f[0].abs() <= 1e-9 && (f[1] - mg).abs() <= 1e-9, "step {s}: {f:?}");
        let mg_moment = cross(plan.box_com[s], [0.0, mg]);
        assert!((m - mg_moment).abs() <= 1e-9, "step {s}: moment {m} vs {mg_moment}");
    }
}

/// Every step of every kind of plan balances the box's weight and its moment to 1e-9.
#[test]
fn every_plan_balances_the_box() {
    let b = BoxParams::paper();
    let o = MultiPlanOptions::new(base(&b));
    let lim = Some(ForceLimit::thrust(25.0, 40.0));
    let far = GraspContact { limit: lim, ..GraspContact::at([b.length - 0.05, b.height / 2.0]) };
    let near = GraspContact { limit: lim, ..GraspContact::at([0.2, b.height]) };
    for (contacts, pivot) in [
        (vec![far, far], PivotContact::Ground),
        (vec![far, near], PivotContact::Ground),
        (vec![far], PivotContact::Grasp(GraspContact { squeeze_max: Some(10.0), ..near })),
        (vec![far, near], PivotContact::None),
    ] {
        assert_statics(&b, &plan_pivot_multi(&b, &contacts, &pivot, &o).unwrap());
    }
}

/// The HYDRUS quad's envelope: its weight and four rotors at full thrust.
fn quad_limit(scale: f64) -> ForceLimit {
    let r = RobotParams::default();
    let m: f64 = r.links.iter().map(|l| l.mass).sum();
    ForceLimit::thrust(m * r.gravity, scale * r.links.len() as f64 * r.thrust_max)
}

/// The heaviest box one robot can pivot at its grasp, kg (bisection on the plan's success).
fn single_limit(limit: ForceLimit) -> f64 {
    let feasible = |mass: f64| {
        let b = BoxParams { mass, ..BoxParams::paper() };
        let o = MultiPlanOptions::new(base(&b));
        let c = GraspContact { limit: Some(limit), ..single_grasp(&b, &o.base) };
        plan_pivot_multi(&b, &[c], &PivotContact::Ground, &o).is_ok()
    };
    let (mut lo, mut hi) = (0.8, 100.0);
    assert!(feasible(lo) && !feasible(hi));
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        if feasible(mid) { lo = mid } else { hi = mid }
    }
    lo
}

/// Two quads side by side on a box 1.3× heavier than one can pivot: one is refused, two share
/// the load equally within their envelopes; a box too heavy for two is refused naming the
/// robots' force limits.
#[test]
fn two_robots_share_a_box_too_heavy_for_one() {
    let lim = quad_limit(1.0);
    let m1 = single_limit(lim);
    let b = BoxParams { mass: 1.3 * m1, ..BoxParams::paper() };
    let o = MultiPlanOptions::new(base(&b));
    let c = GraspContact { limit: Some(lim), ..single_grasp(&b, &o.base) };
    let e = plan_pivot_multi(&b, &[c], &PivotContact::Ground, &o).unwrap_err();
    assert!(matches!(e, HydrusError::Infeasible(_)) && e.to_string().contains("force limit"));
    let plan = plan_pivot_multi(&b, &[c, c], &PivotContact::Ground, &o).unwrap();
    assert_statics(&b, &plan);
    let inr = (std::f64::consts::PI / 16.0).cos();
    for s in 0..plan.angle.len() {
        let [f0, f1] = [plan.grasp_force[s][0], plan.grasp_force[s][1]];
        assert!((f0[0] - f1[0]).abs() < 1e-6 && (f0[1] - f1[1]).abs() < 1e-6, "step {s}");
        assert!(plan.utilisation[s].iter().all(|&u| u <= 1.0 + 1e-9), "step {s}");
    }
    // Together they carry more than one envelope could at the hardest step.
    let peak = plan.grasp_force.iter().map(|f| f[0][1] + f[1][1]).fold(0.0, f64::max);
    assert!(peak - lim.center[1] > lim.radius * inr, "peak {peak}");
    let heavy = BoxParams { mass: 2.5 * m1, ..BoxParams::paper() };
    let e = plan_pivot_multi(&heavy, &[c, c], &PivotContact::Ground, &o).unwrap_err();
    assert!(matches!(e, HydrusError::Infeasible(_)), "{e}");
    assert!(e.to_string().contains("grasp 0's force limit"), "{e}");
    assert!(e.to_string().contains("grasp 1's force limit"), "{e}");
}

/// A weaker and a stronger quad side by side: without the sharing term the paper's cost splits
/// the force evenly and the weaker one is driven onto its envelope; with it both work at the same
/// fraction of their envelope and the weaker one keeps a reserve.
#[test]
fn load_sharing_term_binds() {
    let (weak, strong) = (quad_limit(0.8), quad_limit(1.0));
    let m1 = single_limit(strong);
    let b = BoxParams { mass: 1.3 * m1, ..BoxParams::paper() };
    let o = MultiPlanOptions::new(base(&b));
    let at = single_grasp(&b, &o.base);
    let contacts =
        [GraspContact { limit: Some(weak), ..at }, GraspContact { limit: Some(strong), ..at }];
    let shared = plan_pivot_multi(&b, &contacts, &PivotContact::Ground, &o).unwrap();
    let even = plan_pivot_multi(
        &b,
        &contacts,
        &PivotContact::Ground,
        &MultiPlanOptions { share_weight: 0.0, ..o.clone() },
    )
    .unwrap();
    let inr = (std::f64::consts::PI / 16.0).cos();
    let spread =
        |p: &MultiPlan| p.utilisation.iter().map(|u| (u[0] - u[1]).abs()).fold(0.0, f64::max);
    let weak_peak = |p: &MultiPlan| p.utilisation.iter().map(|u| u[0]).fold(0.0, f64::max);
    eprintln!(
        "spread {} → {}, weak peak {} → {}",
        spread(&even),
        spread(&shared),
        weak_peak(&even),
        weak_peak(&shared)
    );
    assert!(weak_peak(&even) >= inr - 1e-6, "the weak envelope does not bind without sharing");
    assert!(weak_peak(&shared) < inr - 0.01, "sharing leaves the weak robot on its envelope");
    assert!(spread(&shared) < 0.5 * spread(&even));
    assert_statics(&b, &shared);
}

#[test]
fn bad_inputs_name_the_field() {
    let b = BoxParams::paper();
    let o = MultiPlanOptions::new(base(&b));
    let c = single_grasp(&b, &o.base);
    let err = |contacts: &[GraspContact], o: &MultiPlanOptions| {
        plan_pivot_multi(&b, contacts, &PivotContact::Ground, o).unwrap_err().to_string()
    };
    assert!(err(&[], &o).contains("contacts"));
    let bad = GraspContact { limit: Some(ForceLimit { center: [0.0, 0.0], radius: -1.0 }), ..c };
    assert!(err(&[c, bad], &o).contains("contacts[1].limit.radius"));
    let nan = GraspContact::at([f64::NAN, 0.0]);
    assert!(err(&[nan], &o).contains("contacts[0].point[0]"));
    assert!(err(&[c], &MultiPlanOptions { polygon_sides: 3, ..o.clone() }).contains("polygon"));
    let exact =
        MultiPlanOptions { base: PlanOptions { solver: PlanSolver::Exact, ..o.base.clone() }, ..o };
    assert!(err(&[c, c], &exact).contains("solver"));
}
