//! The mission's own logged signals, by name and by offset: one enum gives both, so the values
//! written at every update stay in step with [`MISSION_SIGNALS`].

/// One of the mission's signals (logged after the interaction controller's, as
/// `ctrl_<name>` columns).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    /// The phase's number ([`super::Phase`]).
    Phase,
    /// Estimated box angle θ̂, rad.
    ThetaEst,
    /// Commanded box angle θ_cmd, rad.
    ThetaCmd,
    /// Planned force on the robot f_d (both end effectors), world x, N.
    FPlanX,
    /// Planned force on the robot f_d, world z, N.
    FPlanZ,
    /// |f̂ − f_d| while pivoting, N (NaN otherwise).
    ForceError,
    /// The abort reason's number (0 none).
    AbortReason,
    /// The pivot the plan uses, world x, m.
    PivotX,
    /// The pivot the plan uses, world z, m.
    PivotZ,
    /// The estimator's pivot, world x, m (NaN without estimation, as the rest below).
    EstPivotX,
    /// The estimator's pivot, world z, m.
    EstPivotZ,
    /// The estimator's grasp radius, m.
    EstRadius,
    /// Whether the estimate is usable (0/1).
    EstUsable,
    /// The arc the grasp point covered, deg.
    EstArcDeg,
    /// The arc fit's residual, m.
    EstResidual,
    /// The arc fit's largest standard deviation, m.
    EstSigma,
    /// The estimated gravity moment at θ = 0, N·m.
    EstMoment,
    /// Re-plans so far.
    Replans,
}

impl Signal {
    /// Every signal, in the order they are logged.
    pub const ALL: [Signal; 18] = [
        Self::Phase,
        Self::ThetaEst,
        Self::ThetaCmd,
        Self::FPlanX,
        Self::FPlanZ,
        Self::ForceError,
        Self::AbortReason,
        Self::PivotX,
        Self::PivotZ,
        Self::EstPivotX,
        Self::EstPivotZ,
        Self::EstRadius,
        Self::EstUsable,
        Self::EstArcDeg,
        Self::EstResidual,
        Self::EstSigma,
        Self::EstMoment,
        Self::Replans,
    ];

    /// The logged name.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Phase => "phase",
            Self::ThetaEst => "theta_est",
            Self::ThetaCmd => "theta_cmd",
            Self::FPlanX => "f_plan_x",
            Self::FPlanZ => "f_plan_z",
            Self::ForceError => "force_error",
            Self::AbortReason => "abort_reason",
            Self::PivotX => "pivot_x",
            Self::PivotZ => "pivot_z",
            Self::EstPivotX => "est_pivot_x",
            Self::EstPivotZ => "est_pivot_z",
            Self::EstRadius => "est_radius",
            Self::EstUsable => "est_usable",
            Self::EstArcDeg => "est_arc_deg",
            Self::EstResidual => "est_residual",
            Self::EstSigma => "est_sigma",
            Self::EstMoment => "est_moment",
            Self::Replans => "replans",
        }
    }
}

/// Names of the mission's own signals in the order they are logged (see [`Signal`]).
pub const MISSION_SIGNALS: [&str; Signal::ALL.len()] = {
    let mut names = [""; Signal::ALL.len()];
    let mut i = 0;
    while i < names.len() {
        names[i] = Signal::ALL[i].name();
        i += 1;
    }
    names
};

/// The mission's block of the logged values: the interaction controller's signals, then the
/// mission's from offset `base`.
pub(super) struct SignalBlock {
    pub(super) names: Vec<&'static str>,
    pub(super) values: Vec<f64>,
    base: usize,
}

impl SignalBlock {
    /// The interaction controller's `inner` names followed by the mission's.
    pub(super) fn new(inner: &[&'static str]) -> Self {
        let mut names = inner.to_vec();
        names.extend(MISSION_SIGNALS);
        let values = vec![0.0; names.len()];
        Self { names, values, base: inner.len() }
    }

    /// The interaction controller's values of this update.
    pub(super) fn set_inner(&mut self, inner: &[f64]) {
        self.values[..self.base].copy_from_slice(inner);
    }

    /// Sets one of the mission's signals.
    pub(super) fn set(&mut self, s: Signal, v: f64) {
        self.values[self.base + s as usize] = v;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_signal_sits_at_its_own_offset() {
        for (i, s) in Signal::ALL.iter().enumerate() {
            assert_eq!(*s as usize, i, "{s:?}");
            assert_eq!(MISSION_SIGNALS[i], s.name());
        }
        let mut b = SignalBlock::new(&["a", "b"]);
        b.set(Signal::Replans, 7.0);
        b.set(Signal::Phase, 3.0);
        assert_eq!(b.names[2], "phase");
        assert_eq!(b.values[2], 3.0);
        assert_eq!(*b.values.last().unwrap(), 7.0);
        assert_eq!(b.names.len(), 2 + MISSION_SIGNALS.len());
    }
}
