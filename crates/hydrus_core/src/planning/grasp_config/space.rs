//! The grid as a search space: the free-parameter values of a grid point, the parallel
//! evaluation of a set of points (every root of D = 0 at each), the exhaustive grid with its
//! cost estimate, and the refusal of a search that would run too long.

use std::collections::HashMap;
use std::time::Instant;

use rayon::prelude::*;
use smallvec::SmallVec;

use super::layout::{Layout, contact_solutions};
use super::results::GraspReason;
use super::scoring::{Ctx, Row, Scratch};
use crate::error::{HydrusError, Result};
use crate::progress::Progress;

/// One grid point evaluated: its candidates (one per root of D = 0, or one `no contact
/// solution` row with NaN in the dependent joint).
#[derive(Debug, Clone)]
pub(super) struct PointEval {
    /// Flat index on the free-joint grid.
    pub(super) point: usize,
    /// Joint vectors, one per row, rad.
    pub(super) q: SmallVec<[f64; 16]>,
    /// Whether D = 0 has a root here.
    pub(super) has_root: bool,
    /// Largest sphere distance seen at this point, m.
    pub(super) reach: f64,
    pub(super) rows: SmallVec<[Row; 2]>,
}

impl PointEval {
    /// The best feasible score at this point (+∞ without a feasible row).
    pub(super) fn best_score(&self) -> f64 {
        self.rows
            .iter()
            .filter(|r| r.reason.is_none())
            .map(|r| r.score)
            .fold(f64::INFINITY, f64::min)
    }
}

/// The grid and everything needed to evaluate its points.
pub(super) struct Space<'a> {
    pub(super) layout: &'a Layout,
    pub(super) grid_values: &'a [Vec<f64>],
    pub(super) target: f64,
    pub(super) ctx: &'a Ctx<'a>,
}

impl Space<'_> {
    /// Free-parameter values of flat grid point `k` (row-major over `grid_values`).
    pub(super) fn values_of(&self, k: usize, out: &mut SmallVec<[f64; 8]>) {
        out.clear();
        let mut rest = k;
        let mut tmp: SmallVec<[f64; 8]> = SmallVec::new();
        for v in self.grid_values.iter().rev() {
            tmp.push(v[rest % v.len()]);
            rest /= v.len();
        }
        out.extend(tmp.into_iter().rev());
    }

    /// Evaluates `points` in parallel (results in the same order), one progress unit each.
    pub(super) fn evaluate(&self, points: &[usize], progress: &Progress) -> Result<Vec<PointEval>> {
        let nj = self.layout.nj;
        let n = nj + 1;
        progress.expect(points.len() as u64);
        points
            .par_iter()
            .map_init(Scratch::default, |s, &k| {
                progress.check()?;
                let mut vals = SmallVec::new();
                self.values_of(k, &mut vals);
                let model = self.ctx.model;
                let (qs, count, reach) = contact_solutions(model, self.layout, &vals, self.target);
                let e = if count == 0 {
                    let mut q: SmallVec<[f64; 16]> = SmallVec::from_elem(0.0, nj);
                    self.layout.fill(&vals, &mut q);
                    self.layout.set_dep(f64::NAN, &mut q);
                    let row = Row::empty(n, Some(GraspReason::NoContactSolution));
                    PointEval {
                        point: k,
                        q,
                        has_root: false,
                        reach,
                        rows: smallvec::smallvec![row],
                    }
                } else {
                    let rows = qs
                        .chunks(nj)
                        .map(|q| self.ctx.evaluate(q, s))
                        .collect::<Result<SmallVec<[Row; 2]>>>()?;
                    PointEval { point: k, q: qs, has_root: true, reach, rows }
                };
                progress.advance(1);
                Ok(e)
            })
            .collect()
    }

    /// Up to [`COST_SAMPLE`] points spread evenly over `points` (all of them if fewer).
    pub(super) fn sample(&self, points: &[usize]) -> Vec<usize> {
        let m = points.len().min(COST_SAMPLE);
        let mut v: Vec<usize> = (0..m).map(|i| points[i * points.len() / m]).collect();
        v.dedup();
        v
    }

    /// Refuses a search of `points` grid points at `per_point` s each (wall time, all threads)
    /// when its estimate exceeds `max_seconds`.
    pub(super) fn refuse_beyond(&self, points: usize, per_point: f64, what: &str) -> Result<()> {
        let estimate = points as f64 * per_point;
        let opts = self.ctx.opts;
        if estimate > opts.max_seconds {
            return Err(HydrusError::invalid(
                "resolution_deg",
                opts.resolution_deg,
                format!(
                    "the {what} search would take about {estimate:.0} s ({points} grid points at \
                     {:.3} ms each on {} threads, measured on a sample; {} load steps each), over \
                     max_seconds = {} s: use method \"search\", a coarser resolution_deg, \
                     load_case \"worst\" (fewer load steps) or a larger max_seconds",
                    per_point * 1e3,
                    rayon::current_num_threads(),
                    self.ctx.loads.len(),
                    opts.max_seconds
                ),
            ));
        }
        Ok(())
    }
}

impl Space<'_> {
    /// Every one of the grid's `points` points, in increasing order, after a sample of them
    /// timed for the cost estimate (a grid that would take longer than `max_seconds` is
    /// refused before the rest runs).
    pub(super) fn evaluate_grid(
        &self,
        points: usize,
        progress: &Progress,
    ) -> Result<Vec<PointEval>> {
        let all: Vec<usize> = (0..points).collect();
        let sample = self.sample(&all);
        let t0 = Instant::now();
        let first = self.evaluate(&sample, progress)?;
        let per_point = t0.elapsed().as_secs_f64() / sample.len().max(1) as f64;
        self.refuse_beyond(points, per_point, "grid")?;
        let mut done: HashMap<usize, PointEval> = first.into_iter().map(|e| (e.point, e)).collect();
        let rest: Vec<usize> = all.into_iter().filter(|k| !done.contains_key(k)).collect();
        for e in self.evaluate(&rest, progress)? {
            done.insert(e.point, e);
        }
        let mut v: Vec<PointEval> = done.into_values().collect();
        v.sort_by_key(|e| e.point);
        Ok(v)
    }
}

/// Points timed before a search runs, to estimate its cost.
pub(super) const COST_SAMPLE: usize = 24;
