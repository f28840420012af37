//! A rotor the flight controller is told is weak or lost: the re-allocation without a lost
//! rotor keeps the roll and pitch torque and the thrust of the hover (eq. (3) restricted to
//! those rows), gives up yaw, and is refused where the others cannot hover.

use hydrus_core::control::flight::{FlightController, FlightParams};
use hydrus_core::control::reference::Reference;
use hydrus_core::{HydrusError, RobotModel, RobotParams};
use nalgebra::{Matrix3, Vector3};

/// The default pivot's grasp shape (the optimizer's, rounded), rad.
const GRASP: [f64; 3] = [-1.51, -1.16, -1.50];

fn controller(q: &[f64]) -> FlightController {
    let model = RobotModel::new(RobotParams::default()).unwrap();
    let hold = Reference::hold([0.0, 0.0, 1.0], 0.0, q.to_vec());
    FlightController::new(model, FlightParams::default(), hold, q).unwrap()
}

/// Row `r` of the allocation times the thrusts `f`.
fn wrench_row(ctl: &FlightController, r: usize, f: &[f64]) -> f64 {
    ctl.configuration().allocation.iter().zip(f).map(|(col, fi)| col[r] * fi).sum()
}

#[test]
fn losing_an_inner_rotor_keeps_roll_pitch_and_thrust_on_the_other_three() {
    let mut ctl = controller(&GRASP);
    let before = ctl.feedforward().to_vec();
    assert_eq!(ctl.gains().axes, 4);
    // Independently: the three thrusts that give the hover's roll, pitch and thrust rows.
    let alloc = ctl.configuration().allocation.clone();
    let keep = [0, 2, 3];
    let rows = [0, 1, 3];
    let a = Matrix3::from_fn(|r, k| alloc[keep[k]][rows[r]]);
    let b = Vector3::from_fn(|r, _| wrench_row(&ctl, rows[r], &before));
    let expected = a.try_inverse().unwrap() * b;
    ctl.set_rotor_efficiency(1, 0.0).unwrap();
    let after = ctl.feedforward().to_vec();
    assert_eq!(after[1], 0.0);
    for (k, j) in keep.iter().enumerate() {
        assert!((after[*j] - expected[k]).abs() < 1e-9, "{after:?} vs {expected:?}");
    }
    for r in rows {
        let (w0, w1) = (wrench_row(&ctl, r, &before), wrench_row(&ctl, r, &after));
        assert!((w0 - w1).abs() < 1e-9 * w0.abs().max(1.0), "row {r}: {w0} vs {w1}");
    }
    // What is left of yaw is the drag moments nothing balances now.
    let yaw = wrench_row(&ctl, 2, &after);
    assert!(yaw.abs() > 0.1, "yaw moment {yaw} N m");
    // The design is for z, roll and pitch alone; the rotor is told nothing.
    assert_eq!(ctl.gains().axes, 3);
    assert_eq!(ctl.gains().k.nrows(), 3);
    assert!(ctl.gains().abscissa < 0.0);
    assert_eq!(ctl.rotor_efficiency(), &[1.0, 0.0, 1.0, 1.0]);
}

#[test]
fn a_loss_the_others_cannot_hover_is_refused_and_changes_nothing() {
    // The square shape: without one rotor the other three balance roll and pitch only with
    // the opposite one at zero thrust, under the lower limit.
    let h = std::f64::consts::FRAC_PI_2;
    let mut ctl = controller(&[h, h, h]);
    let before = ctl.feedforward().to_vec();
    let e = ctl.set_rotor_efficiency(0, 0.0).unwrap_err();
    assert!(matches!(e, HydrusError::Infeasible(_)), "{e}");
    assert!(e.to_string().contains("without rotor 0") && e.to_string().contains(" N"), "{e}");
    assert_eq!(ctl.feedforward(), &before[..]);
    assert_eq!(ctl.rotor_efficiency(), &[1.0; 4]);
    assert_eq!(ctl.gains().axes, 4);
}

#[test]
fn bad_rotor_efficiencies_are_refused_naming_the_field() {
    let mut ctl = controller(&GRASP);
    for (rotor, k, field) in [
        (4, 0.5, "rotor"),
        (1, 1.5, "efficiency"),
        (1, -0.1, "efficiency"),
        (1, f64::NAN, "efficiency"),
    ] {
        let e = ctl.set_rotor_efficiency(rotor, k).unwrap_err();
        assert!(
            matches!(&e, HydrusError::InvalidParams { field: f, .. } if f == field),
            "{rotor} {k}: {e}"
        );
    }
    ctl.set_rotor_efficiency(1, 0.0).unwrap();
    let e = ctl.set_rotor_efficiency(2, 0.0).unwrap_err();
    assert!(e.to_string().contains("already lost"), "{e}");
    ctl.set_rotor_efficiency(2, 0.7).unwrap(); // a weak rotor next to a lost one is fine
    assert_eq!(ctl.rotor_efficiency(), &[1.0, 0.0, 0.7, 1.0]);
}
