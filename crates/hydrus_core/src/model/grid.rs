//! The free-grid evaluator: hover thrust (3), its variance, the control authority mt(q),
//! feasibility and the hover joint statics for a batch of joint vectors (millions), in parallel.
//!
//! Every row gives exactly what [`RobotModel::at`] gives at that joint vector without an external
//! wrench (thrust within 1e-9 N): the same checks in the same order, the same closed-form
//! authority. Work is split into chunks of rows (rayon `par_chunks`, one reused
//! [`Configuration`] per worker through `try_for_each_init`), and nothing is allocated per row.
//!
//! For the quad (n = 4) a dedicated kernel runs eight rows at a time in lanes the compiler can
//! vectorise, inlined (through `pulp`'s run-time dispatch, no `unsafe` here) into code built for
//! the widest instructions the CPU has: AVX-512 or AVX2 + FMA where available, SSE2 otherwise.
//! Multiply–adds are fused where the CPU has FMA (a quarter of the kernel's time), so results
//! differ between CPUs with and without FMA by rounding only (1e-16 relative; both are checked
//! against the model). It uses a branch-free
//! `sin_cos`, the kinematics reduced to the plane, and the allocation
//! inverted through the null space of its two constant rows: with `Q = [A; K]`, where
//! `A = [p_y; −p_x]` depends on q and `K = [c; 1]` does not, and `N` (4×2) an orthonormal basis of
//! `ker K`, `K⁺` a right inverse of K, `G = (A N)⁻¹`:
//! `Q⁻¹ = [N G,  (I − N G A) K⁺]` (one 2×2 inverse per row). Rows where this is not provably
//! as well conditioned as the model requires (`‖Q‖_F ‖Q⁻¹‖_F ≥ 0.99 / SINGULAR_RATIO`; the
//! Frobenius condition number bounds the 2-norm one from above), or with |q| ≥ 1e5, go through
//! [`RobotModel::evaluate_into`] instead, so singularity decisions are the model's own. Other n
//! use `evaluate_into` for every row (allocation-free for n ≤ 4; the n > 4 authority LP allocates).

use nalgebra::{Matrix4, Vector3};
use rayon::prelude::*;

use super::JOINT_ANGLE_LIMIT;

use super::fastmath::{SIN_COS_RANGE, has_fma, madd, sin_cos};
use crate::error::{HydrusError, Result};
use crate::model::{
    Configuration, Infeasibility, JOINT_LIMIT_TOLERANCE, RobotModel, SINGULAR_RATIO,
};

/// Names of the grid reason codes ([`GridEvaluation::reason`]); code 0 (`""`) is feasible.
pub const GRID_REASONS: [&str; 5] =
    ["", "joint limit", "self-collision", "singular allocation", "thrust out of limits"];

/// Reason code of a model infeasibility (index into [`GRID_REASONS`]).
pub fn reason_code(r: Option<&Infeasibility>) -> u8 {
    match r {
        None => 0,
        Some(Infeasibility::JointLimit { .. }) => 1,
        Some(Infeasibility::SelfCollision { .. }) => 2,
        Some(Infeasibility::SingularAllocation) => 3,
        Some(Infeasibility::ThrustOutOfLimits { .. }) => 4,
    }
}

/// Results of [`RobotModel::evaluate_grid`] for M joint vectors, row-major, SI units.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GridEvaluation {
    /// Number of links n.
    pub n_links: usize,
    /// Hover thrust F = Q⁻¹ [0; M g] per rotor (eq. 3), N, M × n.
    pub hover_thrust: Vec<f64>,
    /// Population variance of the hover thrust, N², M.
    pub thrust_variance: Vec<f64>,
    /// Control authority mt(q) (roll, pitch, yaw), N·m, M × 3; zero when infeasible.
    pub authority: Vec<f64>,
    /// First reason the row cannot hover, as an index into [`GRID_REASONS`] (0: feasible), M.
    pub reason: Vec<u8>,
    /// Whether the row can hover (`reason == 0`), M.
    pub feasible: Vec<bool>,
    /// Hover joint statics (rotor drag moments about the joint axes), N·m, M × (n − 1); empty
    /// when not requested ([`RobotModel::evaluate_grid_into`] with `joint_torque = false`).
    pub joint_torque: Vec<f64>,
}

impl GridEvaluation {
    /// Number of rows M.
    pub fn len(&self) -> usize {
        self.reason.len()
    }

    /// `true` when there are no rows.
    pub fn is_empty(&self) -> bool {
        self.reason.is_empty()
    }

    /// Whether row `i` can hover.
    pub fn is_feasible(&self, i: usize) -> bool {
        self.reason[i] == 0
    }
}

/// Rows per parallel task.
const CHUNK: usize = 2048;
/// Lanes of the quad kernel.
const LANES: usize = 8;

impl RobotModel {
    /// Evaluates the model at every row of `q_batch` (row-major, M × (n − 1) joint angles, rad).
    ///
    /// Errors: [`HydrusError::InvalidParams`] naming `q_batch` for a length that is not a
    /// multiple of n − 1, or `q_batch[i, j]` for a non-finite value.
    pub fn evaluate_grid(&self, q_batch: &[f64]) -> Result<GridEvaluation> {
        let mut out = GridEvaluation::default();
        self.evaluate_grid_into(q_batch, &mut out, true)?;
        Ok(out)
    }

    /// Like [`RobotModel::evaluate_grid`], writing into `out` and reusing its buffers when the
    /// sizes match; with `joint_torque = false` the joint statics are neither computed nor
    /// stored (a quarter of the bytes written, for sweeps that only need the hover quantities).
    pub fn evaluate_grid_into(
        &self,
        q_batch: &[f64],
        out: &mut GridEvaluation,
        joint_torque: bool,
    ) -> Result<()> {
        let n = self.n_links();
        let rows = batch_rows(self, q_batch)?;
        out.n_links = n;
        // `vec![0.0; len]` maps zeroed pages that the workers fault in, in parallel.
        let fresh = |v: &mut Vec<f64>, len: usize| {
            if v.len() != len {
                *v = vec![0.0f64; len];
            }
        };
        fresh(&mut out.hover_thrust, rows * n);
        fresh(&mut out.thrust_variance, rows);
        fresh(&mut out.authority, rows * 3);
        fresh(&mut out.joint_torque, if joint_torque { rows * (n - 1) } else { 0 });
        zeroed(&mut out.reason, rows);
        zeroed(&mut out.feasible, rows);
        self.evaluate_grid_to(
            q_batch,
            GridOutput {
                hover_thrust: &mut out.hover_thrust,
                thrust_variance: &mut out.thrust_variance,
                authority: &mut out.authority,
                reason: &mut out.reason,
                feasible: &mut out.feasible,
                joint_torque: &mut out.joint_torque,
            },
        )
    }

    /// Like [`RobotModel::evaluate_grid`], writing into caller-owned slices (e.g. arrays reused
    /// between batches, so that no fresh memory has to be faulted in). Errors name the slice
    /// whose length does not match the batch.
    pub fn evaluate_grid_to(&self, q_batch: &[f64], out: GridOutput<'_>) -> Result<()> {
        grid_with(self, q_batch, out, has_fma())
    }
}

/// Resizes `v` to `len` zeros, lazily (fresh zeroed memory is faulted in by the workers).
fn zeroed<T: Copy + Default>(v: &mut Vec<T>, len: usize) {
    if v.len() != len {
        *v = Vec::new();
        v.resize(len, T::default());
    }
}

/// Output slices of [`RobotModel::evaluate_grid_to`] (the layout of [`GridEvaluation`]).
#[derive(Debug)]
pub struct GridOutput<'a> {
    /// Hover thrust, N, M × n.
    pub hover_thrust: &'a mut [f64],
    /// Thrust variance, N², M.
    pub thrust_variance: &'a mut [f64],
    /// Control authority, N·m, M × 3.
    pub authority: &'a mut [f64],
    /// Reason codes ([`GRID_REASONS`]), M.
    pub reason: &'a mut [u8],
    /// Feasibility (`reason == 0`), M.
    pub feasible: &'a mut [bool],
    /// Hover joint statics, N·m, M × (n − 1), or empty: not computed.
    pub joint_torque: &'a mut [f64],
}

/// Number of rows of a batch; errors if its length is not a multiple of n − 1.
fn batch_rows(model: &RobotModel, q_batch: &[f64]) -> Result<usize> {
    let nj = model.n_links() - 1;
    if !q_batch.len().is_multiple_of(nj) {
        return Err(HydrusError::invalid(
            "q_batch",
            format!("{} values", q_batch.len()),
            format!("expected M rows of {nj} joint angles"),
        ));
    }
    // Refused up front, for the quad kernel and the generic path alike.
    if let Some(k) = q_batch.iter().position(|v| !v.is_finite() || v.abs() > JOINT_ANGLE_LIMIT) {
        return Err(HydrusError::invalid(
            format!("q_batch[{}, {}]", k / nj, k % nj),
            q_batch[k],
            format!("must be finite and within ±{JOINT_ANGLE_LIMIT} rad (2π)"),
        ));
    }
    Ok(q_batch.len() / nj)
}

/// [`RobotModel::evaluate_grid_to`] with the quad kernel's multiply–adds fused (`fma`, needs hardware FMA
/// to be fast) or not; the two differ by rounding only.
fn grid_with(model: &RobotModel, q_batch: &[f64], out: GridOutput<'_>, fma: bool) -> Result<()> {
    let n = model.n_links();
    let nj = n - 1;
    let rows = batch_rows(model, q_batch)?;
    for (name, len, want) in [
        ("out.hover_thrust", out.hover_thrust.len(), rows * n),
        ("out.thrust_variance", out.thrust_variance.len(), rows),
        ("out.authority", out.authority.len(), rows * 3),
        ("out.reason_code", out.reason.len(), rows),
        ("out.feasible", out.feasible.len(), rows),
        ("out.joint_torque", out.joint_torque.len(), rows * nj),
    ] {
        if len != want && !(name == "out.joint_torque" && len == 0) {
            return Err(HydrusError::invalid(
                name,
                format!("{len} values"),
                format!("expected {want} for {rows} rows"),
            ));
        }
    }
    let quad = QuadKernel::new(model, fma);
    // Joint statics per chunk, or an empty slice per chunk when they are not requested.
    let jt_chunks: Vec<&mut [f64]> = if out.joint_torque.is_empty() {
        (0..rows.div_ceil(CHUNK)).map(|_| &mut [][..]).collect()
    } else {
        out.joint_torque.chunks_mut(CHUNK * nj).collect()
    };
    let arch = pulp::Arch::new();
    let chunks = q_batch
        .par_chunks(CHUNK * nj)
        .zip(out.hover_thrust.par_chunks_mut(CHUNK * n))
        .zip(out.thrust_variance.par_chunks_mut(CHUNK))
        .zip(out.authority.par_chunks_mut(CHUNK * 3))
        .zip(out.reason.par_chunks_mut(CHUNK))
        .zip(jt_chunks)
        .zip(out.feasible.par_chunks_mut(CHUNK))
        .enumerate();
    chunks.try_for_each_init(
        Configuration::default,
        |cfg, (k, ((((((q, th), var), au), re), jt), fe))| {
            let mut rows = Rows { first: k * CHUNK, q, th, var, au, re, jt, n };
            match &quad {
                Some(kernel) => arch.dispatch(QuadJob { kernel, model, rows: &mut rows, cfg })?,
                None => {
                    (0..rows.re.len()).try_for_each(|r| generic_row(model, &mut rows, r, cfg))?
                }
            }
            for (f, r) in fe.iter_mut().zip(rows.re.iter()) {
                *f = *r == 0;
            }
            Ok(())
        },
    )
}

/// One chunk's input and output slices.
struct Rows<'a> {
    first: usize,
    q: &'a [f64],
    th: &'a mut [f64],
    var: &'a mut [f64],
    au: &'a mut [f64],
    re: &'a mut [u8],
    jt: &'a mut [f64],
    n: usize,
}

/// Evaluates row `r` of the chunk with the full model.
fn generic_row(
    model: &RobotModel,
    rows: &mut Rows<'_>,
    r: usize,
    cfg: &mut Configuration,
) -> Result<()> {
    let (n, nj) = (rows.n, rows.n - 1);
    let q = &rows.q[r * nj..(r + 1) * nj];
    if let Some(j) = q.iter().position(|v| !v.is_finite()) {
        return Err(HydrusError::invalid(
            format!("q_batch[{}, {j}]", rows.first + r),
            q[j],
            "must be finite",
        ));
    }
    model.evaluate_into(q, Vector3::zeros(), Vector3::zeros(), cfg)?;
    rows.th[r * n..(r + 1) * n].copy_from_slice(&cfg.hover_thrust);
    rows.var[r] = cfg.thrust_variance;
    rows.au[r * 3..(r + 1) * 3].copy_from_slice(&cfg.authority);
    rows.re[r] = reason_code(cfg.infeasibility.as_ref());
    if !rows.jt.is_empty() {
        rows.jt[r * nj..(r + 1) * nj].copy_from_slice(&cfg.joint_torque);
    }
    Ok(())
}

/// One chunk for the quad kernel, run by `pulp` with the widest vector instructions the CPU
/// has (AVX2 + FMA where available, detected at run time; SSE2 otherwise): the kernel is
/// inlined into a function compiled for them, so its lane loops vectorise to that width.
struct QuadJob<'a, 'b> {
    kernel: &'a QuadKernel,
    model: &'a RobotModel,
    rows: &'a mut Rows<'b>,
    cfg: &'a mut Configuration,
}

impl pulp::WithSimd for QuadJob<'_, '_> {
    type Output = Result<()>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Result<()> {
        if self.kernel.fma {
            self.kernel.run::<true>(self.model, self.rows, self.cfg)
        } else {
            self.kernel.run::<false>(self.model, self.rows, self.cfg)
        }
    }
}

/// Constants of the quad kernel, derived once from the model.
struct QuadKernel {
    l: f64,
    /// CoG = Σ_i (a_i c_i − b_i s_i, a_i s_i + b_i c_i) over the link directions (c_i, s_i).
    cog_coef: [[f64; 2]; 4],
    mg: f64,
    rotor: [[f64; 2]; 4],
    drag: [f64; 4],
    base: usize,
    /// Head sphere (root frame, constant), tail sphere (link 4 frame), (guard + r)², (2r)².
    ee: Option<([f64; 2], [f64; 2], f64, f64)>,
    /// (2 · guard radius)².
    guard2: f64,
    jmin: f64,
    jmax: f64,
    fmin: f64,
    fmax: f64,
    /// Right inverse K⁺ of the constant rows K = [c; 1] (4×2).
    kp: [[f64; 2]; 4],
    /// Orthonormal basis N of ker K (4×2).
    nb: [[f64; 2]; 4],
    /// ‖K‖_F².
    k_norm2: f64,
    /// Fused multiply–add in hardware ([`madd`]).
    fma: bool,
}

impl QuadKernel {
    fn new(model: &RobotModel, fma: bool) -> Option<Self> {
        if model.n_links() != 4 {
            return None;
        }
        let p = model.params();
        let c: [f64; 4] = std::array::from_fn(|i| model.rotor_drag(i));
        // K Kᵀ = [[Σc², Σc], [Σc, 4]].
        let (s2, s1) = (c.iter().map(|x| x * x).sum::<f64>(), c.iter().sum::<f64>());
        let det = 4.0 * s2 - s1 * s1;
        if det <= 1e-12 * (4.0 * s2).max(1e-300) {
            return None; // equal drag on every rotor: Q is always singular
        }
        let inv = [[4.0 / det, -s1 / det], [-s1 / det, s2 / det]];
        let kp =
            std::array::from_fn(|i| [c[i] * inv[0][0] + inv[1][0], c[i] * inv[0][1] + inv[1][1]]);
        // ker K: eigenvectors of KᵀK for its two zero eigenvalues.
        let ktk = Matrix4::from_fn(|i, j| c[i] * c[j] + 1.0);
        let eig = ktk.symmetric_eigen();
        let mut idx = [0usize, 1, 2, 3];
        idx.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let nb =
            std::array::from_fn(|i| [eig.eigenvectors[(i, idx[0])], eig.eigenvectors[(i, idx[1])]]);
        let ee = model.ee_local().map(|local| {
            let ee = p.end_effector.as_ref().expect("ee_local implies end_effector");
            let gr = p.rotor_guard_radius + ee.sphere_radius;
            (
                [local[0].x, local[0].y],
                [local[1].x, local[1].y],
                gr * gr,
                (2.0 * ee.sphere_radius).powi(2),
            )
        });
        let total_mass: f64 = (0..4).map(|i| model.body_mass(i)).sum();
        // Body i's CoM is Σ_{j<i} l e_j + R(ψ_i) com_i, so link direction e_j carries
        // l Σ_{i>j} m_i + m_j com_j,x along itself and m_j com_j,y across.
        let cog_coef = std::array::from_fn(|j| {
            let beyond: f64 = (j + 1..4).map(|i| model.body_mass(i)).sum();
            let (m, c) = (model.body_mass(j), model.body_com(j));
            [(p.link_length * beyond + m * c.x) / total_mass, m * c.y / total_mass]
        });
        Some(Self {
            l: p.link_length,
            cog_coef,
            mg: total_mass * p.gravity,
            rotor: std::array::from_fn(|i| [p.links[i].rotor[0], p.links[i].rotor[1]]),
            drag: c,
            base: p.baselink - 1,
            ee,
            guard2: (2.0 * p.rotor_guard_radius).powi(2),
            jmin: p.joint_min - JOINT_LIMIT_TOLERANCE,
            jmax: p.joint_max + JOINT_LIMIT_TOLERANCE,
            fmin: p.thrust_min,
            fmax: p.thrust_max,
            kp,
            nb,
            k_norm2: s2 + 4.0,
            fma,
        })
    }

    /// Runs the chunk in blocks of [`LANES`] rows; the tail and the rare rows the kernel cannot
    /// decide go through the model.
    #[inline(always)]
    fn run<const F: bool>(
        &self,
        model: &RobotModel,
        rows: &mut Rows<'_>,
        cfg: &mut Configuration,
    ) -> Result<()> {
        let m = rows.re.len();
        let mut r = 0;
        while r + LANES <= m {
            let q = &rows.q[r * 3..(r + LANES) * 3];
            if q.iter().all(|v| v.abs() < SIN_COS_RANGE) {
                let fallback = self.block::<F>(r, rows);
                for (l, &f) in fallback.iter().enumerate() {
                    if f {
                        generic_row(model, rows, r + l, cfg)?;
                    }
                }
            } else {
                for l in 0..LANES {
                    generic_row(model, rows, r + l, cfg)?;
                }
            }
            r += LANES;
        }
        for t in r..m {
            generic_row(model, rows, t, cfg)?;
        }
        Ok(())
    }

    /// Rows `r .. r + LANES`; returns which lanes must be recomputed by the model. The
    /// stages below are inlined into one loop nest per lane block (so that they vectorise
    /// together): kinematics, the allocation's inverse, hover statics and feasibility, the
    /// authority, the stores.
    #[inline(always)]
    fn block<const F: bool>(&self, r: usize, rows: &mut Rows<'_>) -> [bool; LANES] {
        const L: usize = LANES;
        let q = &rows.q[r * 3..(r + L) * 3];
        let q: [[f64; L]; 3] = std::array::from_fn(|j| std::array::from_fn(|l| q[3 * l + j]));
        let k = self.kinematics::<F>(&q);
        let (inv, fallback) = self.inverse::<F>(&k);
        let (f, var, bad) = self.statics::<F>(&q, &k, &inv);
        let auth = self.authority(&f, &inv, &bad);
        self.store(r, rows, &f, &var, &bad, &auth);
        fallback
    }

    /// Link directions, link origins, the CoG and the rotors in the root frame, per lane.
    #[inline(always)]
    fn kinematics<const F: bool>(&self, q: &[[f64; LANES]; 3]) -> Kinematics {
        const L: usize = LANES;
        let m = |a: f64, b: f64, c: f64| madd::<F>(a, b, c);
        // Link yaws ψ_1 = 0, ψ_2 = q0, ψ_3 = q0 + q1, ψ_4 = q0 + q1 + q2 (the model's sums).
        let mut k = Kinematics::default();
        for l in 0..L {
            let y2 = q[0][l] + q[1][l];
            let y3 = y2 + q[2][l];
            k.cs[0][l] = 1.0;
            k.sn[0][l] = 0.0;
            (k.sn[1][l], k.cs[1][l]) = sin_cos::<F>(q[0][l]);
            (k.sn[2][l], k.cs[2][l]) = sin_cos::<F>(y2);
            (k.sn[3][l], k.cs[3][l]) = sin_cos::<F>(y3);
        }
        let ll = self.l;
        for i in 1..4 {
            for l in 0..L {
                k.ox[i][l] = m(k.cs[i - 1][l], ll, k.ox[i - 1][l]);
                k.oy[i][l] = m(k.sn[i - 1][l], ll, k.oy[i - 1][l]);
            }
        }
        // CoG: linear in the link directions (coefficients precomputed); rotors (root frame).
        for i in 0..4 {
            let [ga, gb] = self.cog_coef[i];
            let [px, py] = self.rotor[i];
            for l in 0..L {
                let (c, s) = (k.cs[i][l], k.sn[i][l]);
                k.gx[l] = m(ga, c, m(-gb, s, k.gx[l]));
                k.gy[l] = m(ga, s, m(gb, c, k.gy[l]));
                k.rx[i][l] = m(c, px, m(-s, py, k.ox[i][l]));
                k.ry[i][l] = m(s, px, m(c, py, k.oy[i][l]));
            }
        }
        k
    }

    /// The inverse allocation Q⁻¹ (4×4 per lane) and which lanes are too badly conditioned for
    /// it (they go through the model).
    #[inline(always)]
    fn inverse<const F: bool>(&self, k: &Kinematics) -> ([[[f64; LANES]; 4]; 4], [bool; LANES]) {
        const L: usize = LANES;
        let m = |a: f64, b: f64, c: f64| madd::<F>(a, b, c);
        let (gx, gy, rx, ry) = (&k.gx, &k.gy, &k.rx, &k.ry);
        // In the root frame, A = [r_y; −r_x]. The CoG drops out of A N because 1ᵀN = 0 (the
        // thrust row of K is all ones), and the frame C only turns the roll/pitch columns:
        // A_C = R_cᵀ (A − J g 1ᵀ) with J g = (g_y, −g_x), so G_C = (A N)⁻¹ R_c and
        // Q⁻¹[:, 2..4] = K⁺ − N (A N)⁻¹ (A K⁺ − J g e₂ᵀ) (1ᵀK⁺ = e₂ᵀ).
        let mut an = [[[0.0; L]; 2]; 2];
        let mut bk = [[[0.0; L]; 2]; 2];
        let mut qn2 = [self.k_norm2; L];
        for i in 0..4 {
            let (nb, kp) = (self.nb[i], self.kp[i]);
            for l in 0..L {
                let a = [ry[i][l], -rx[i][l]];
                let (dx, dy) = (rx[i][l] - gx[l], ry[i][l] - gy[l]);
                qn2[l] = m(dx, dx, m(dy, dy, qn2[l]));
                for rr in 0..2 {
                    for c in 0..2 {
                        an[rr][c][l] = m(a[rr], nb[c], an[rr][c][l]);
                        bk[rr][c][l] = m(a[rr], kp[c], bk[rr][c][l]);
                    }
                }
            }
        }
        let b = self.base;
        let mut inv = [[[0.0; L]; 4]; 4];
        let mut fallback = [false; L];
        for l in 0..L {
            let det = m(an[0][0][l], an[1][1][l], -(an[0][1][l] * an[1][0][l]));
            let g =
                [[an[1][1][l] / det, -an[0][1][l] / det], [-an[1][0][l] / det, an[0][0][l] / det]];
            let (cb, sb) = (k.cs[b][l], k.sn[b][l]);
            let gc = [
                [m(g[0][0], cb, g[0][1] * sb), m(-g[0][0], sb, g[0][1] * cb)],
                [m(g[1][0], cb, g[1][1] * sb), m(-g[1][0], sb, g[1][1] * cb)],
            ];
            let bt = [bk[0][1][l] - gy[l], bk[1][1][l] + gx[l]];
            let mut in2 = 0.0;
            for i in 0..4 {
                let nb = self.nb[i];
                let ng = [m(nb[0], g[0][0], nb[1] * g[1][0]), m(nb[0], g[0][1], nb[1] * g[1][1])];
                let row = [
                    m(nb[0], gc[0][0], nb[1] * gc[1][0]),
                    m(nb[0], gc[0][1], nb[1] * gc[1][1]),
                    self.kp[i][0] - m(ng[0], bk[0][0][l], ng[1] * bk[1][0][l]),
                    self.kp[i][1] - m(ng[0], bt[0], ng[1] * bt[1]),
                ];
                for k in 0..4 {
                    inv[i][k][l] = row[k];
                    in2 = m(row[k], row[k], in2);
                }
            }
            let limit = 0.99 / SINGULAR_RATIO;
            // NaN (det = 0) must fall back too, hence not `>=`.
            let cond = qn2[l] * in2;
            fallback[l] = cond.is_nan() || cond >= limit * limit;
        }
        (inv, fallback)
    }

    /// Hover thrust, its variance and the reason code per lane (joint limit, self-collision,
    /// thrust out of limits); branch-free per lane (non-short-circuit `|`, selects) so that
    /// the loops stay vectorised.
    #[inline(always)]
    fn statics<const F: bool>(
        &self,
        q: &[[f64; LANES]; 3],
        k: &Kinematics,
        inv: &[[[f64; LANES]; 4]; 4],
    ) -> ([[f64; LANES]; 4], [f64; LANES], [u8; LANES]) {
        const L: usize = LANES;
        let m = |a: f64, b: f64, c: f64| madd::<F>(a, b, c);
        let (rx, ry) = (&k.rx, &k.ry);
        let mut f = [[0.0; L]; 4];
        for i in 0..4 {
            for l in 0..L {
                f[i][l] = inv[i][3][l] * self.mg;
            }
        }
        let mut var = [0.0; L];
        let mut bad = [0u8; L];
        for l in 0..L {
            let mean = (f[0][l] + f[1][l] + f[2][l] + f[3][l]) / 4.0;
            let d = [f[0][l] - mean, f[1][l] - mean, f[2][l] - mean, f[3][l] - mean];
            var[l] = m(d[0], d[0], m(d[1], d[1], m(d[2], d[2], d[3] * d[3]))) / 4.0;
            let out = |v: f64| (v < self.jmin) | (v > self.jmax);
            let joint = out(q[0][l]) | out(q[1][l]) | out(q[2][l]);
            let d2 = |i: usize, j: usize| {
                let (dx, dy) = (rx[i][l] - rx[j][l], ry[i][l] - ry[j][l]);
                m(dx, dx, dy * dy)
            };
            let g2 = self.guard2;
            let mut collide = (d2(0, 2) < g2) | (d2(0, 3) < g2) | (d2(1, 3) < g2);
            if let Some((head, tail, ge2, ee2)) = self.ee {
                let (c, s) = (k.cs[3][l], k.sn[3][l]);
                let tx = m(c, tail[0], m(-s, tail[1], k.ox[3][l]));
                let ty = m(s, tail[0], m(c, tail[1], k.oy[3][l]));
                let dp = |x: f64, y: f64, i: usize| {
                    let (dx, dy) = (x - rx[i][l], y - ry[i][l]);
                    m(dx, dx, dy * dy)
                };
                let (hx, hy) = (head[0], head[1]);
                collide |= (dp(hx, hy, 1) < ge2) | (dp(hx, hy, 2) < ge2) | (dp(hx, hy, 3) < ge2);
                collide |= (dp(tx, ty, 0) < ge2) | (dp(tx, ty, 1) < ge2) | (dp(tx, ty, 2) < ge2);
                let (dx, dy) = (hx - tx, hy - ty);
                collide |= m(dx, dx, dy * dy) < ee2;
            }
            let out_f = |v: f64| (v < self.fmin) | (v > self.fmax);
            let thrust = out_f(f[0][l]) | out_f(f[1][l]) | out_f(f[2][l]) | out_f(f[3][l]);
            bad[l] = if joint {
                1
            } else if collide {
                2
            } else if thrust {
                4
            } else {
                0
            };
        }
        (f, var, bad)
    }

    /// Authority per axis and lane: the rotor minimising margin_i / |Q⁻¹_ik| is found by
    /// cross-multiplication (no division), then one division; (1, 0) stands for +∞ and
    /// entries with |Q⁻¹_ik| ≤ 1e-15 are skipped, as in the model.
    #[inline(always)]
    fn authority(
        &self,
        f: &[[f64; LANES]; 4],
        inv: &[[[f64; LANES]; 4]; 4],
        bad: &[u8; LANES],
    ) -> [[f64; LANES]; 3] {
        const L: usize = LANES;
        let mut margin = [[0.0; L]; 4];
        for i in 0..4 {
            for l in 0..L {
                let v = f[i][l];
                margin[i][l] = (self.fmax - v).min(v - self.fmin).max(0.0);
            }
        }
        let mut auth = [[0.0; L]; 3];
        for k in 0..3 {
            for l in 0..L {
                let (mut bm, mut bd) = (1.0, 0.0);
                for i in 0..4 {
                    let d = inv[i][k][l].abs();
                    let d = if d > 1e-15 { d } else { 0.0 };
                    let m = margin[i][l];
                    let better = m * bd < bm * d;
                    bm = if better { m } else { bm };
                    bd = if better { d } else { bd };
                }
                auth[k][l] = if bad[l] == 0 { bm / bd } else { 0.0 };
            }
        }
        auth
    }

    /// Stores the block's rows, through fixed-size block slices (no per-element bounds
    /// checks), with the hover joint statics (the drag moments) when asked for.
    #[inline(always)]
    fn store(
        &self,
        r: usize,
        rows: &mut Rows<'_>,
        f: &[[f64; LANES]; 4],
        var: &[f64; LANES],
        bad: &[u8; LANES],
        auth: &[[f64; LANES]; 3],
    ) {
        const L: usize = LANES;
        let th: &mut [f64; 4 * L] = (&mut rows.th[r * 4..(r + L) * 4]).try_into().expect("block");
        let var_out: &mut [f64; L] = (&mut rows.var[r..r + L]).try_into().expect("block");
        let au: &mut [f64; 3 * L] = (&mut rows.au[r * 3..(r + L) * 3]).try_into().expect("block");
        let re: &mut [u8; L] = (&mut rows.re[r..r + L]).try_into().expect("block");
        if rows.jt.is_empty() {
            for l in 0..L {
                for i in 0..4 {
                    th[4 * l + i] = f[i][l];
                }
                for k in 0..3 {
                    au[3 * l + k] = auth[k][l];
                }
            }
        } else {
            let jt: &mut [f64; 3 * L] =
                (&mut rows.jt[r * 3..(r + L) * 3]).try_into().expect("block");
            for l in 0..L {
                let t3 = self.drag[3] * f[3][l];
                let t2 = self.drag[2] * f[2][l] + t3;
                let t1 = self.drag[1] * f[1][l] + t2;
                for i in 0..4 {
                    th[4 * l + i] = f[i][l];
                }
                for k in 0..3 {
                    au[3 * l + k] = auth[k][l];
                }
                jt[3 * l] = -t1;
                jt[3 * l + 1] = -t2;
                jt[3 * l + 2] = -t3;
            }
        }
        *var_out = *var;
        *re = *bad;
    }
}

/// One block's kinematics, per lane: link direction cosines and sines, link origins, the CoG
/// and the rotors in the root frame, m.
#[derive(Default)]
struct Kinematics {
    cs: [[f64; LANES]; 4],
    sn: [[f64; LANES]; 4],
    ox: [[f64; LANES]; 4],
    oy: [[f64; LANES]; 4],
    gx: [f64; LANES],
    gy: [f64; LANES],
    rx: [[f64; LANES]; 4],
    ry: [[f64; LANES]; 4],
}

#[cfg(test)]
mod tests;
