//! The search space's layout: which joints are gridded (the mirror pairs of the symmetric
//! family, or every joint but the middle one), the grid's axes, and the contact constraint
//! D = 0 solved for the dependent joint at a grid point.

use smallvec::SmallVec;

use super::geometry::{dependent_arms, roots_bisect, separation, solve_single_joint};
use crate::model::RobotModel;

/// Which joints are gridded and how a grid point maps to a joint vector.
pub(super) struct Layout {
    pub(super) nj: usize,
    pub(super) symmetric: bool,
    /// Independent parameters gridded (for symmetric: mirror-pair indices i < ⌈nj/2⌉).
    pub(super) free: Vec<usize>,
    /// The dependent parameter.
    pub(super) dep: usize,
}

impl Layout {
    pub(super) fn new(nj: usize, symmetric: bool) -> Self {
        if symmetric {
            let m = nj.div_ceil(2);
            Self { nj, symmetric, free: (0..m - 1).collect(), dep: m - 1 }
        } else {
            let dep = nj / 2;
            Self { nj, symmetric, free: (0..nj).filter(|&j| j != dep).collect(), dep }
        }
    }

    /// Joints taking parameter `i`.
    pub(super) fn joints_of(&self, i: usize) -> SmallVec<[usize; 2]> {
        let mut v = SmallVec::new();
        v.push(i);
        if self.symmetric && self.nj - 1 - i != i {
            v.push(self.nj - 1 - i);
        }
        v
    }

    pub(super) fn dependent_joints(&self) -> Vec<usize> {
        self.joints_of(self.dep).to_vec()
    }

    /// Writes the free values into `q` (the dependent joints untouched).
    pub(super) fn fill(&self, values: &[f64], q: &mut [f64]) {
        for (k, &i) in self.free.iter().enumerate() {
            for j in self.joints_of(i) {
                q[j] = values[k];
            }
        }
    }

    pub(super) fn set_dep(&self, v: f64, q: &mut [f64]) {
        for j in self.joints_of(self.dep) {
            q[j] = v;
        }
    }
}

/// Grid values over `[lo, hi]` at `step` (both ends included when the step divides the range).
pub(super) fn grid_axis(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let k = ((hi - lo) / step + 1e-9).floor() as usize;
    (0..=k).map(|i| (lo + i as f64 * step).min(hi)).collect()
}

/// Candidate joint vectors at one grid point; also the largest separation seen there.
pub(super) fn contact_solutions(
    model: &RobotModel,
    layout: &Layout,
    values: &[f64],
    target: f64,
) -> (SmallVec<[f64; 16]>, usize, f64) {
    let nj = layout.nj;
    let mut q: SmallVec<[f64; 8]> = SmallVec::from_elem(0.0, nj);
    layout.fill(values, &mut q);
    let mut roots = [0.0f64; 8];
    let deps = layout.joints_of(layout.dep);
    let (count, reach) = if deps.len() == 1 {
        let mut two = [0.0; 2];
        let c = solve_single_joint(model, &q, layout.dep, target, &mut two);
        roots[..2].copy_from_slice(&two);
        (c, max_separation_single(model, &q, layout.dep))
    } else {
        let mut qq = q.clone();
        let f = |v: f64| {
            let mut qv = qq.clone();
            layout.set_dep(v, &mut qv);
            separation(model, &qv) - target
        };
        let c = roots_bisect(&f, -std::f64::consts::PI, std::f64::consts::PI, 1440, &mut roots);
        let reach = (0..=1440)
            .map(|k| {
                layout.set_dep(
                    -std::f64::consts::PI + k as f64 * std::f64::consts::TAU / 1440.0,
                    &mut qq,
                );
                separation(model, &qq)
            })
            .fold(0.0, f64::max);
        (c, reach)
    };
    let mut out = SmallVec::new();
    for &r in &roots[..count] {
        layout.set_dep(r, &mut q);
        out.extend_from_slice(&q);
    }
    (out, count, reach)
}

/// Largest sphere distance over the dependent joint: |P| + |T| (see [`dependent_arms`]).
pub(super) fn max_separation_single(model: &RobotModel, q: &[f64], dep: usize) -> f64 {
    dependent_arms(model, q, dep).map_or(0.0, |(p, t)| p.norm() + t.norm())
}
