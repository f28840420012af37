//! The lateral hold (docs/physics.md §15): the mission's response to a load across the pivot
//! plane on the grasp (a push on the box, a side gust).
//!
//! The plan is planar: nothing holds the box across the pivot plane but the ground's friction
//! at the pivot edge, the position loop's y axis (M k_p ≈ 10 N/m with the contact gains) and
//! the joint impedance, which the squeeze needs soft (20 N·m/rad). A 2 N push across the box
//! then moves the grasp 4–8 cm across (the arms bend and the robot gives way) and the box
//! yaws about one corner of its pivot edge, which slides 11–21 mm. Once the fault monitor
//! finds the lateral load ([`FaultMonitor::observe_lateral_force`]), the mission stiffens
//! what holds the grasp across for as long as the box is carried (take-off, hover, pivot; not
//! in a tumble): the
//! y axis's PID becomes [`LATERAL_PID`] and the joint impedance's gains scale by
//! [`LATERAL_IMPEDANCE_SCALE`]. Not with a stalled servo (stiffening the other joints against
//! one that holds its angle squeezed the box out of the grip in every stall run of the faults
//! campaign); the watch does not fire on an FT sensor found biased (a drift reads a lateral
//! force that is not there), but a hold engaged before a bias is found stays on (the stiff
//! lateral loop's tilt can make the force residual take the push itself for a bias). Healthy
//! runs never see it (the watch never fires).
//!
//! [`FaultMonitor::observe_lateral_force`]: crate::control::fault_monitor::FaultMonitor::observe_lateral_force

use super::MissionController;
use super::phases::Phase;

/// The y axis's PID gains of the lateral hold (`[k_p, k_i, k_d]`, 1/s², 1/s³, 1/s): 6×, 10×
/// and 2.5× the contact gains' (3.0, 0.2, 6.0). Over 5 seeds of the 2 N push the edge slides
/// 2.3–2.9 mm with them (19–20 mm without) and θ̂ is off by at most 0.33–0.49°; an integral
/// gain of 4 winds up more while the push lasts and left θ̂ up to 0.53° off after it, 12 and
/// 24 for `k_p` 0.61° and 0.73°.
pub const LATERAL_PID: [f64; 3] = [18.0, 2.0, 15.0];

/// The factors on the joint impedance's stiffness and damping during the lateral hold, 1
/// (20 → 150 N·m/rad, 3 → 10 N·m·s/rad): the arms no longer bend under the load across
/// (the stiffer position loop alone leaves 10–11 mm of edge slide).
pub const LATERAL_IMPEDANCE_SCALE: [f64; 2] = [7.5, 10.0 / 3.0];

impl MissionController {
    /// Watches the FT force across the pivot plane while the box is in the grip and holds the
    /// grasp stiffly across once a lateral load is found, until the grip lets go (with
    /// `MissionParams.lateral_hold`; without, the load is only logged).
    pub(super) fn hold_laterally(&mut self, t: f64, phase: Phase) {
        // Not while tumbling: the lowering's edge switch loads the grasp across, and a held
        // grasp left the box 2.6° off its predicted yaw after a tumble and a stand-up (0.5°).
        let gripped = phase.carries_box() && self.tumble.is_none();
        let f_y = self.inter.force_estimate().y;
        let load = self.faults.observe_lateral_force(t, f_y, gripped);
        let flight = self.inter.flight();
        let e_y = flight.setpoint().map_or(f64::NAN, |sp| flight.estimate().cog.y - sp.position.y);
        self.faults.observe_drift(t, e_y, gripped);
        let allowed = gripped && self.params.lateral_hold && !self.faults.servo_stalled();
        self.lateral_hold = allowed && (self.lateral_hold || load);
        let on = self.lateral_hold;
        self.inter.flight_mut().lateral_pid = on.then_some(LATERAL_PID);
        self.inter.impedance_scale = if on { LATERAL_IMPEDANCE_SCALE } else { [1.0, 1.0] };
    }
}
