//! The sequence planner: how many tumbles (and whether a final stand-up) move a box lying at a
//! start pose a goal distance along its axis, and where it ends.
//!
//! A box lying at [`BoxPose`] `(x, y, ψ)` travels towards its near end, `d̂ = −(cos ψ, sin ψ)`:
//! the pivot edge e₀ is the end at `centre + (L/2) d̂` and the grasped far end the other one.
//! Each tumble moves the centre by `L + H` along `d̂` and leaves the box lying with the same
//! axis (upside down), its next pivot edge again the end towards `d̂`; a stand-up (a pivot to
//! 90°) moves it by `(L + H) / 2` and leaves it standing on an end face.

use super::super::approach::BoxPose;
use crate::error::{HydrusError, Result, check_finite};
use crate::params::{BoxParams, Params};

/// Most tumbles one sequence plans.
pub const MAX_TUMBLES: usize = 50;

/// How far to go.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TumbleGoal {
    /// This many tumbles.
    Tumbles(usize),
    /// This far along the travel direction, m (≥ 0): the tumbles, and a final stand-up when
    /// it ends closer to the goal.
    Distance(f64),
}

/// One move of a sequence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TumbleStep {
    /// `false`: a tumble (0 → 180°); `true`: the final stand-up (0 → 90°).
    pub stand_up: bool,
    /// The pivot edge's midpoint on the ground (x, y), world, m.
    pub pivot: [f64; 2],
    /// Where the box rests after the move.
    pub after: BoxPose,
}

/// A planned sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct TumbleSequence {
    /// Number of tumbles.
    pub tumbles: usize,
    /// Whether a stand-up ends the sequence.
    pub stand_up: bool,
    /// The travel direction (unit, world x–y).
    pub direction: [f64; 2],
    /// The moves in order.
    pub steps: Vec<TumbleStep>,
    /// Where the box ends.
    pub final_pose: BoxPose,
    /// How far the centre moves along the travel direction, m.
    pub displacement: f64,
    /// Distance left to the goal, m (signed: positive short of it; 0 for a number of tumbles).
    pub goal_error: f64,
}

/// Plans the moves that take box `b`, lying at `start` (not upright), towards `goal`.
///
/// # Errors
/// [`HydrusError::InvalidParams`] for an upright start, a non-finite pose, a negative or
/// non-finite distance, or more than [`MAX_TUMBLES`] tumbles.
pub fn plan_sequence(b: &BoxParams, start: BoxPose, goal: TumbleGoal) -> Result<TumbleSequence> {
    b.validate()?;
    for (f, v) in [("start.x", start.x), ("start.y", start.y), ("start.yaw", start.yaw)] {
        check_finite(f, v)?;
    }
    if start.upright {
        return Err(HydrusError::invalid("start.upright", true, "a tumble starts lying flat"));
    }
    let pitch = b.length + b.height;
    let (tumbles, stand_up, goal_d) = match goal {
        TumbleGoal::Tumbles(n) => (n, false, None),
        TumbleGoal::Distance(d) => {
            check_finite("distance", d)?;
            if d < 0.0 {
                return Err(HydrusError::invalid("distance", d, "must be >= 0"));
            }
            // The candidates n tumbles, n tumbles and a stand-up, n + 1 tumbles: the closest.
            let n = (d / pitch).floor();
            let cands = [(n, false), (n, true), (n + 1.0, false)];
            let reach = |(k, s): (f64, bool)| k * pitch + if s { pitch / 2.0 } else { 0.0 };
            let best = cands
                .into_iter()
                .min_by(|a, c| (reach(*a) - d).abs().total_cmp(&(reach(*c) - d).abs()))
                .unwrap_or((n, false));
            (best.0.min(f64::MAX) as usize, best.1, Some(d))
        }
    };
    if tumbles > MAX_TUMBLES {
        return Err(HydrusError::invalid(
            "tumbles",
            tumbles,
            format!("must be at most {MAX_TUMBLES}"),
        ));
    }
    let dir = [-start.yaw.cos(), -start.yaw.sin()];
    let mut steps = Vec::with_capacity(tumbles + 1);
    let mut centre = [start.x, start.y];
    let at = |c: [f64; 2], s: f64| [c[0] + dir[0] * s, c[1] + dir[1] * s];
    for _ in 0..tumbles {
        let pivot = at(centre, b.length / 2.0);
        centre = at(centre, pitch);
        let after = BoxPose { x: centre[0], y: centre[1], yaw: start.yaw, upright: false };
        steps.push(TumbleStep { stand_up: false, pivot, after });
    }
    if stand_up {
        let pivot = at(centre, b.length / 2.0);
        centre = at(centre, pitch / 2.0);
        let after = BoxPose { x: centre[0], y: centre[1], yaw: start.yaw, upright: true };
        steps.push(TumbleStep { stand_up: true, pivot, after });
    }
    let final_pose = steps.last().map_or(start, |s| s.after);
    let displacement = tumbles as f64 * pitch + if stand_up { pitch / 2.0 } else { 0.0 };
    Ok(TumbleSequence {
        tumbles,
        stand_up,
        direction: dir,
        steps,
        final_pose,
        displacement,
        goal_error: goal_d.map_or(0.0, |d| d - displacement),
    })
}
