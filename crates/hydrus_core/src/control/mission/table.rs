//! The force plan as the mission's lookup table over the box angle.

use serde::{Deserialize, Serialize};

use crate::error::{HydrusError, Result};
use crate::planning::PivotPlan;

/// A pivot plan as a lookup table over the box angle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PivotTable {
    /// Box angle θ, rad, ascending.
    pub angle: Vec<f64>,
    /// Grasp force f_R on the box (x, z), N.
    pub grasp_force: Vec<[f64; 2]>,
    /// Grasp point p_R relative to the pivot (x, z), m.
    pub grasp_point: Vec<[f64; 2]>,
    /// Squeeze per end effector, N.
    pub squeeze: Vec<f64>,
}

impl From<&PivotPlan> for PivotTable {
    /// The mission's lookup table of a force plan: its angles, grasp forces, grasp points
    /// (relative to the pivot edge, which the plan puts at the origin) and squeeze.
    fn from(plan: &PivotPlan) -> Self {
        Self {
            angle: plan.angle.clone(),
            grasp_force: plan.grasp_force.clone(),
            grasp_point: plan.grasp_point.clone(),
            squeeze: plan.squeeze_force.clone(),
        }
    }
}

impl PivotTable {
    /// Checks lengths, ordering and finiteness.
    pub fn validate(&self) -> Result<()> {
        let n = self.angle.len();
        if n < 2
            || self.grasp_force.len() != n
            || self.grasp_point.len() != n
            || self.squeeze.len() != n
        {
            return Err(HydrusError::invalid(
                "plan",
                format!("{n} angles"),
                "needs >= 2 steps and equal lengths",
            ));
        }
        if self.angle.windows(2).any(|w| w[1] <= w[0]) {
            return Err(HydrusError::invalid("plan.angle", "?", "must be strictly increasing"));
        }
        let all = self
            .angle
            .iter()
            .chain(self.squeeze.iter())
            .chain(self.grasp_force.iter().flatten())
            .chain(self.grasp_point.iter().flatten());
        if let Some(v) = all.into_iter().find(|v| !v.is_finite()) {
            return Err(HydrusError::invalid("plan", v, "must be finite"));
        }
        Ok(())
    }

    /// Linear interpolation at θ (clamped to the table): (f_R, p_R, squeeze).
    pub fn at(&self, theta: f64) -> ([f64; 2], [f64; 2], f64) {
        let a = &self.angle;
        let th = theta.clamp(a[0], a[a.len() - 1]);
        let i = a.partition_point(|x| *x <= th).clamp(1, a.len() - 1);
        let s = (th - a[i - 1]) / (a[i] - a[i - 1]);
        let lerp = |p: [f64; 2], q: [f64; 2]| [p[0] + (q[0] - p[0]) * s, p[1] + (q[1] - p[1]) * s];
        (
            lerp(self.grasp_force[i - 1], self.grasp_force[i]),
            lerp(self.grasp_point[i - 1], self.grasp_point[i]),
            self.squeeze[i - 1] + (self.squeeze[i] - self.squeeze[i - 1]) * s,
        )
    }
}
