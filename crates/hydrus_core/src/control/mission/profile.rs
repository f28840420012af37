//! What differs between the single mission and each role of a cooperative one: where it starts,
//! how it ends and where its box angle comes from (a [`MissionProfile`]), what its estimation
//! does ([`Estimation`]), and what the other robots' missions tell it at every tick
//! ([`Coordination`]).

use super::abort::AbortReason;

/// Where the mission starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// Standing on its legs with the box grasped: the ground phase keeps the rotors idle while
    /// the joint impedance builds the squeeze.
    Ground,
    /// In the air, already grasping (over the box, or holding a box off the ground): the ground
    /// phase keeps the rotors on and holds the start position while the squeeze builds and the
    /// planned force at θ = 0 comes in along a smooth ramp.
    Airborne,
}

/// How the mission ends once the pivot reaches its end angle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// Opens the grip, retreats and hovers (the paper's mission).
    ReleaseAndRetreat,
    /// Keeps the grasp, the squeeze and the planned force at the final angle (pivoting in the
    /// air, where the box would fall if a robot let go).
    Hold,
}

/// Where the estimated box angle θ̂ comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AngleSource {
    /// The robot's own pose and the box geometry (where its grasp lies on its circle about the
    /// pivot edge).
    OwnPose,
    /// The commanded angle θ_cmd on the shared phase clock alone (the take-off ramp, then
    /// `pivot_rate_deg` from the start of the pivot): for a robot that holds the pivot itself,
    /// whose own pose says nothing about the box angle.
    Schedule,
}

/// The shape of one robot's mission.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MissionProfile {
    /// Where it starts.
    pub start: Start,
    /// How it ends.
    pub ending: Ending,
    /// Where θ̂ comes from.
    pub angle: AngleSource,
}

impl MissionProfile {
    /// The paper's mission: from the ground, released at the end, θ̂ from the robot's pose.
    pub fn single() -> Self {
        Self {
            start: Start::Ground,
            ending: Ending::ReleaseAndRetreat,
            angle: AngleSource::OwnPose,
        }
    }

    /// A robot of a cooperative mission that turns the box at its own grasp.
    pub fn turning(start: Start, ending: Ending) -> Self {
        Self { start, ending, angle: AngleSource::OwnPose }
    }

    /// The robot that holds the box's pivot in the air: airborne, holding at the end, its
    /// angle on the shared schedule.
    pub fn pivot_holder() -> Self {
        Self { start: Start::Airborne, ending: Ending::Hold, angle: AngleSource::Schedule }
    }
}

/// What the online estimation of the pivot and the box's moment does (docs/physics.md §8.7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Estimation {
    /// No estimation: the plan's pivot and θ̂ from the believed geometry.
    Off,
    /// The estimator runs on the robot's own sensors and is recorded, θ̂ is taken about the
    /// plan's pivot as with re-planning, but the plan is never re-solved: for a robot of a
    /// cooperative mission, whose force carries only its share of the box's moment (the moment
    /// fit is then not the box's) and whose plan is the shared one.
    Observe,
    /// As `Observe`, and the force plan is solved again whenever the estimate has moved far
    /// enough from the geometry and mass the current plan was made for.
    Replan,
}

/// What the other robots' missions tell this one before a tick (the shared phase clock).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Coordination {
    /// The hover may give way to the pivot (a cooperative mission holds it until every robot
    /// is ready).
    pub pivot_gate: bool,
    /// Abort with this reason at the next update, unless the mission is already over
    /// (released, retreating, done or aborted): one robot's abort is every robot's.
    pub abort: Option<AbortReason>,
}

impl Default for Coordination {
    /// Alone: the gate open, no abort asked for.
    fn default() -> Self {
        Self { pivot_gate: true, abort: None }
    }
}
