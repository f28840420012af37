//! Hover thrust from the allocation (3) and joint statics (5).

use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

use smallvec::SmallVec;

use super::{Configuration, RobotModel, SINGULAR_RATIO, gram, rot_z};
use crate::error::{HydrusError, Result};

/// Solves `Q F = w` for the hover thrust `F` (rows: roll, pitch, yaw torque, total thrust).
///
/// n = 4: `F = Q⁻¹ w`; n > 4: the minimum-norm solution `Qᵀ (Q Qᵀ)⁻¹ w`; n = 3: the yaw row is
/// dropped (three rotors cannot also balance yaw). When Q has lost rank (σ_min/σ_max below
/// [`SINGULAR_RATIO`]) the pseudo-inverse solution is written, as the lab's code does, and
/// `true` is returned. Allocation-free.
pub(crate) fn solve_allocation(
    cols: &[Vector4<f64>],
    w: &Vector4<f64>,
    out: &mut Vec<f64>,
) -> bool {
    let n = cols.len();
    out.clear();
    match n {
        3 => {
            let a = Matrix3::from_fn(|r, c| cols[c][[0, 1, 3][r]]);
            let rhs = Vector3::new(w[0], w[1], w[3]);
            let sv = a.singular_values();
            let singular = sv.min() < SINGULAR_RATIO * sv.max();
            let f = if singular {
                a.pseudo_inverse(SINGULAR_RATIO * sv.max()).expect("eps >= 0") * rhs
            } else {
                a.lu().solve(&rhs).unwrap_or_else(Vector3::zeros)
            };
            out.extend(f.iter());
            singular
        }
        4 => {
            let q = Matrix4::from_columns(&[cols[0], cols[1], cols[2], cols[3]]);
            let sv = q.singular_values();
            let singular = sv.min() < SINGULAR_RATIO * sv.max();
            let f = if singular {
                q.pseudo_inverse(SINGULAR_RATIO * sv.max()).expect("eps >= 0") * w
            } else {
                q.lu().solve(w).unwrap_or_else(Vector4::zeros)
            };
            out.extend(f.iter());
            singular
        }
        _ => {
            let g = gram(cols);
            let eig = g.symmetric_eigen();
            let (lmin, lmax) = (eig.eigenvalues.min(), eig.eigenvalues.max());
            let singular = lmin < SINGULAR_RATIO * SINGULAR_RATIO * lmax;
            let y = if singular {
                let mut inv = Matrix4::zeros();
                for k in 0..4 {
                    let l = eig.eigenvalues[k];
                    if l > SINGULAR_RATIO * SINGULAR_RATIO * lmax {
                        let v = eig.eigenvectors.column(k);
                        inv += v * v.transpose() / l;
                    }
                }
                inv * w
            } else {
                g.cholesky().map(|c| c.solve(w)).unwrap_or_else(Vector4::zeros)
            };
            out.extend(cols.iter().map(|c| c.dot(&y)));
            singular
        }
    }
}

/// Static joint torques with forces on the end effectors (the joint rows of (5)).
///
/// The balance assumed: the end-effector forces `f_k` (root frame) act on the spheres; the hover
/// thrust `F` balances the vertical force and all three moments about the CoG, and the in-plane
/// net force is carried by a small tilt of the whole robot, so that rotor i also pushes with
/// `h_i = −f_xy F_i / ΣF` (its share of the thrust). The z-moment of those tilt components is
/// included in the yaw row, so the whole robot is in exact quasi-static equilibrium and the joint
/// torques are the same whichever end of the chain is taken as the root. Joint j's torque is
/// `τ_j = −Σ` (z-moments about joint j of every load on the links beyond it): end-effector
/// forces, rotor tilt components and rotor drag moments `c_i F_i` (vertical forces have no
/// moment about the vertical joint axes).
#[derive(Debug, Clone, PartialEq)]
pub struct JointStatics {
    /// Joint torques the servos must apply, N·m (n − 1).
    pub torque: Vec<f64>,
    /// Hover thrust with the end-effector wrench and the tilt balance, N (n).
    pub hover_thrust: Vec<f64>,
    /// Horizontal force the tilted thrust must supply (= −Σ f_k,xy), root frame, N.
    pub tilt_force: Vector3<f64>,
}

pub(crate) fn joint_torques(
    model: &RobotModel,
    q: &[f64],
    ee_forces: &[Vector3<f64>; 2],
) -> Result<JointStatics> {
    let c = model.at(q, Vector3::zeros(), Vector3::zeros())?;
    let mut out = JointStatics {
        torque: Vec::with_capacity(q.len()),
        hover_thrust: Vec::with_capacity(q.len() + 1),
        tilt_force: Vector3::zeros(),
    };
    joint_torques_into(model, &c, ee_forces, &mut out)?;
    Ok(out)
}

/// The body of [`joint_torques`] at an evaluated configuration; allocation-free for n ≤ 8 once
/// `out` has held a result of this robot (the modified allocation lives on the stack).
pub(crate) fn joint_torques_into(
    model: &RobotModel,
    c: &Configuration,
    ee_forces: &[Vector3<f64>; 2],
    out: &mut JointStatics,
) -> Result<()> {
    for (k, f) in ee_forces.iter().enumerate() {
        if !f.iter().all(|x| x.is_finite()) {
            return Err(HydrusError::invalid(
                format!("ee_forces[{k}]"),
                format!("{:?}", f.as_slice()),
                "must be finite",
            ));
        }
    }
    let Some(pos) = c.ee_positions else {
        return Err(HydrusError::invalid(
            "ee_forces",
            "end effectors",
            "the robot has no end effectors (end_effector = None)",
        ));
    };
    let n = model.n_links();
    if c.n_links() != n || c.allocation.len() != n {
        return Err(HydrusError::invalid(
            "configuration",
            format!("{} links", c.n_links()),
            format!("was not evaluated with this {n}-link model"),
        ));
    }
    let g = model.params().gravity;
    let f_net = ee_forces[0] + ee_forces[1];
    let tau_root = (pos[0] - c.cog).cross(&ee_forces[0]) + (pos[1] - c.cog).cross(&ee_forces[1]);
    let rc = rot_z(c.cog_yaw);
    let f_c = rc.transpose() * f_net;
    let tau_c = rc.transpose() * tau_root;
    let total = c.total_mass * g - f_c.z;
    if total <= 0.0 {
        return Err(HydrusError::Infeasible(format!(
            "end-effector forces lift the robot (net upward force {:.3} N exceeds its weight)",
            f_c.z
        )));
    }
    // Yaw row with the z-moment of each rotor's tilt component (linear in F_i).
    let cols: SmallVec<[Vector4<f64>; 8]> = c
        .allocation
        .iter()
        .zip(&c.rotor_positions)
        .map(|(col, p)| {
            let beta = -(p.x * f_c.y - p.y * f_c.x) / total;
            Vector4::new(col[0], col[1], col[2] + beta, 1.0)
        })
        .collect();
    let w = Vector4::new(-tau_c.x, -tau_c.y, -tau_c.z, total);
    if solve_allocation(&cols, &w, &mut out.hover_thrust) {
        return Err(HydrusError::Infeasible("singular allocation".into()));
    }
    let thrust = &out.hover_thrust;
    let f_xy = Vector3::new(f_net.x, f_net.y, 0.0);
    let tilt = |i: usize| -f_xy * (thrust[i] / total);
    let moment_z = |r: &Vector3<f64>, o: &Vector3<f64>, f: &Vector3<f64>| {
        let d = r - o;
        d.x * f.y - d.y * f.x
    };
    out.torque.clear();
    for j in 0..n - 1 {
        let o = c.link_origins[j + 1];
        let mut m = moment_z(&pos[1], &o, &ee_forces[1]);
        for i in j + 1..n {
            m += model.rotor_drag(i) * thrust[i]
                + moment_z(&c.rotor_positions_root[i], &o, &tilt(i));
        }
        out.torque.push(-m);
    }
    out.tilt_force = -f_xy;
    Ok(())
}
