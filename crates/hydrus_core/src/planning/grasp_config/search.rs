//! The scalable grasp search: a coarse sub-grid of the resolution lattice, then a pattern search
//! from its best points down to the lattice resolution.
//!
//! The lattice is the grid of [`super::optimize_grasp`] (every free parameter on
//! `resolution_deg` steps over the joint limits). The search evaluates exactly the candidates the
//! grid would evaluate at the points it visits (D = 0 solved for the dependent joint, every
//! root, the same checks and score), so the answer is one of the grid's candidates:
//!
//! 1. **Coarse.** Every `S`-th lattice index per free axis (and the last one), `S` the number of
//!    lattice steps in 5°, doubled while the sub-grid has more than [`COARSE_POINTS`] points
//!    (5° for the hexa, 20° for the octa at 0.5°). Its cost is measured on a sample first and the
//!    search refused when the estimate exceeds `max_seconds`.
//! 2. **Seeds.** The [`SEEDS`] coarse points with the best feasible scores (each point's best
//!    root).
//! 3. **Pattern search.** From each seed with step `s = S/2`: evaluate the 3^d − 1 neighbours
//!    `x + s·δ`, δ ∈ {−1, 0, 1}^d (clamped to the lattice); move to the best if it scores lower,
//!    else halve `s`; stop after step 1 finds nothing better. All seeds advance together, their
//!    new points evaluated in one parallel batch; points are never evaluated twice.
//!
//! The result lists every point visited (in increasing grid-point order). It equals the
//! exhaustive grid's optimum whenever that optimum is reached by descent from a seed; the tests
//! compare it with the exhaustive grid at the coarse resolution (never worse) and, for the quad,
//! at the full one.

use std::collections::HashMap;
use std::time::Instant;

use super::{PointEval, Space};
use crate::error::Result;
use crate::progress::Progress;

/// Largest number of points of the coarse sub-grid (its step doubles until it fits).
pub const COARSE_POINTS: usize = 8_000;

/// Number of coarse points the pattern search starts from.
pub const SEEDS: usize = 6;

/// Coarse step in degrees before doubling.
pub const COARSE_DEG: f64 = 5.0;

/// The indices `0, S, 2S, …` of an axis of `len` lattice values, and its last index.
fn coarse_axis(len: usize, stride: usize) -> Vec<usize> {
    let mut v: Vec<usize> = (0..len).step_by(stride.max(1)).collect();
    if v.last() != Some(&(len - 1)) {
        v.push(len - 1);
    }
    v
}

/// Row-major flat index of `idx` on axes of lengths `lens`.
fn flat(idx: &[usize], lens: &[usize]) -> usize {
    idx.iter().zip(lens).fold(0, |acc, (i, l)| acc * l + i)
}

/// The per-axis indices of flat point `k`.
fn unflat(mut k: usize, lens: &[usize]) -> Vec<usize> {
    let mut v = vec![0; lens.len()];
    for (j, l) in lens.iter().enumerate().rev() {
        v[j] = k % l;
        k /= l;
    }
    v
}

/// Every point of the product of `axes` (row-major flat indices on `lens`).
fn product(axes: &[Vec<usize>], lens: &[usize]) -> Vec<usize> {
    let mut out = vec![Vec::<usize>::new()];
    for a in axes {
        out = out
            .into_iter()
            .flat_map(|p| {
                a.iter().map(move |&i| {
                    let mut q = p.clone();
                    q.push(i);
                    q
                })
            })
            .collect();
    }
    let mut v: Vec<usize> = out.iter().map(|p| flat(p, lens)).collect();
    v.sort_unstable();
    v
}

/// The lattice neighbours `x + s·δ` of flat point `k`, δ ∈ {−1, 0, 1}^d \ {0}, clamped.
fn neighbours(k: usize, s: usize, lens: &[usize]) -> Vec<usize> {
    let x = unflat(k, lens);
    let d = lens.len();
    let mut out = Vec::with_capacity(3usize.pow(d as u32));
    for code in 0..3usize.pow(d as u32) {
        let mut c = code;
        let mut y = x.clone();
        for (j, l) in lens.iter().enumerate() {
            let step = c % 3;
            c /= 3;
            y[j] = match step {
                0 => x[j].saturating_sub(s),
                1 => x[j],
                _ => (x[j] + s).min(l - 1),
            };
        }
        let f = flat(&y, lens);
        if f != k {
            out.push(f);
        }
    }
    out.sort_unstable();
    out.dedup();
    out
}

/// Score order: lower score first, then the lower grid point (deterministic ties).
fn better(a: (f64, usize), b: (f64, usize)) -> bool {
    a.0 < b.0 || (a.0 == b.0 && a.1 < b.1)
}

/// Runs the search over `space` (see the module docs); every visited point, in increasing order.
pub(super) fn search(space: &Space<'_>, progress: &Progress) -> Result<Vec<PointEval>> {
    let lens: Vec<usize> = space.grid_values.iter().map(Vec::len).collect();
    let d = lens.len();
    let len = lens.iter().copied().max().unwrap_or(1);
    let res = space.ctx.opts.resolution_deg;
    let mut stride = ((COARSE_DEG / res).round() as usize).max(1);
    while coarse_axis(len, stride).len().saturating_pow(d as u32) > COARSE_POINTS && stride < len {
        stride *= 2;
    }
    let axes: Vec<Vec<usize>> = lens.iter().map(|&l| coarse_axis(l, stride)).collect();
    let coarse = product(&axes, &lens);

    // Measure on a sample, refuse a search too long, then the rest of the coarse grid.
    let sample = space.sample(&coarse);
    let t0 = Instant::now();
    let mut memo: HashMap<usize, PointEval> =
        space.evaluate(&sample, progress)?.into_iter().map(|e| (e.point, e)).collect();
    let per_point = t0.elapsed().as_secs_f64() / sample.len().max(1) as f64;
    let halvings = usize::BITS - stride.leading_zeros();
    let refine = SEEDS * (3usize.pow(d as u32) - 1) * (halvings as usize + 2);
    space.refuse_beyond(coarse.len() + refine, per_point, "scalable")?;
    let rest: Vec<usize> = coarse.iter().copied().filter(|k| !memo.contains_key(k)).collect();
    for e in space.evaluate(&rest, progress)? {
        memo.insert(e.point, e);
    }
    progress.expect(refine as u64);

    // Seeds: the best coarse points.
    let mut ranked: Vec<(f64, usize)> =
        coarse.iter().map(|k| (memo[k].best_score(), *k)).filter(|(s, _)| s.is_finite()).collect();
    ranked.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    // (score, point, step) of every active seed.
    let mut active: Vec<(f64, usize, usize)> =
        ranked.iter().take(SEEDS).map(|&(s, k)| (s, k, stride / 2)).collect();
    active.retain(|a| a.2 > 0);
    while !active.is_empty() {
        let mut batch: Vec<usize> = active
            .iter()
            .flat_map(|&(_, k, s)| neighbours(k, s, &lens))
            .filter(|k| !memo.contains_key(k))
            .collect();
        batch.sort_unstable();
        batch.dedup();
        for e in space.evaluate(&batch, progress)? {
            memo.insert(e.point, e);
        }
        for a in active.iter_mut() {
            let (score, k, s) = *a;
            let best = neighbours(k, s, &lens)
                .into_iter()
                .map(|j| (memo[&j].best_score(), j))
                .fold((score, k), |acc, c| if better(c, acc) { c } else { acc });
            *a = if best.1 != k { (best.0, best.1, s) } else { (score, k, s / 2) };
        }
        active.retain(|a| a.2 > 0);
        // Two seeds that met follow the same path: keep one.
        active.sort_by_key(|a| (a.1, a.2));
        active.dedup_by_key(|a| (a.1, a.2));
    }
    let mut v: Vec<PointEval> = memo.into_values().collect();
    v.sort_by_key(|e| e.point);
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lattice_helpers() {
        assert_eq!(coarse_axis(361, 10).len(), 37);
        assert_eq!(coarse_axis(361, 40), vec![0, 40, 80, 120, 160, 200, 240, 280, 320, 360]);
        assert_eq!(coarse_axis(10, 4), vec![0, 4, 8, 9]);
        let lens = [5, 7];
        for k in 0..35 {
            assert_eq!(flat(&unflat(k, &lens), &lens), k);
        }
        // Corner (0, 0) with step 2: (0, 2), (2, 0), (2, 2).
        assert_eq!(neighbours(0, 2, &lens), vec![2, 14, 16]);
        assert_eq!(neighbours(flat(&[2, 3], &lens), 1, &lens).len(), 8);
        assert_eq!(product(&[vec![0, 4], vec![1, 6]], &lens), vec![1, 6, 29, 34]);
    }
}
