//! Aerodynamics the planner does not model: rotor downwash on the box and ground effect.
//!
//! **Downwash** (a momentum-conserving round turbulent jet below each rotor,
//! docs/physics.md §6): with hover-induced velocity `v_h = √(T / (2ρA))`, `A = πR²`, the
//! axial velocity at distance `s` downstream of the rotor plane and `r` from its axis is
//!
//! ```text
//! u(s, r) = U_c(s) · exp(−(r / b(s))²),   b(s) = R + k s,   U_c(s) = 2 v_h R / b(s)
//! ```
//!
//! so that the jet starts at the fully developed slipstream velocity `2 v_h`, its momentum flux
//! `ρ ∫ u² dA = T` is conserved (`U_c b` is constant), and its centreline decays like `1/s`
//! far away (k = `jet_spread`, ≈ 0.1 for round jets). Each face of the box that the flow hits
//! is split into patches; a patch of area `a` with outward normal `n` receives the drag
//! `½ ρ C_d u² a |n·e|` along the flow direction `e` (projected-area drag), applied at the patch
//! centre. `downwash_gain` scales the result (0 disables it).
//!
//! **Ground effect** (Cheeseman–Bennett): `T_IGE / T_OGE = 1 / (1 − (R / 4h)²)` for rotor height
//! `h` above the ground plane, with `h` clipped below `ground_effect_min_height · R` where the
//! formula stops being meaningful (factor ≤ 4/3 at the default 0.5).
//!
//! **Wind** (a `wind` fault, docs/physics.md §15): quadratic drag `½ ρ C_d A |v| v` of the air
//! moving at `v` relative to a body: [`drag`], with the drag area of a link
//! ([`LINK_DRAG_AREA`]) or of the box seen along the flow ([`box_drag_area`]).

use hydrus_core::BoxParams;
use nalgebra::{UnitQuaternion, Vector3};
/// Air density of the wind's drag, kg/m³ (sea level, 15 °C).
pub const AIR_DENSITY: f64 = 1.225;

/// Frontal area of one link for the wind: its beam (0.6 m × 3 cm) and its rotor guard seen from
/// the side (0.4 m × 2 cm) at the HYDRUS link's size, m².
const LINK_AREA: f64 = 0.026;

/// Drag coefficient of a link (a cylinder across the flow).
const LINK_DRAG_COEFFICIENT: f64 = 1.2;

/// Drag area `C_d A` of one link, m².
pub const LINK_DRAG_AREA: f64 = LINK_DRAG_COEFFICIENT * LINK_AREA;

/// Drag coefficient of the box (a bluff body).
const BOX_DRAG_COEFFICIENT: f64 = 1.05;

/// Quadratic drag of air moving at `rel` (m/s) relative to a body of drag area `cd_a` (m²), N.
pub fn drag(rel: Vector3<f64>, cd_a: f64) -> Vector3<f64> {
    rel * (0.5 * AIR_DENSITY * cd_a * rel.norm())
}

/// Drag area `C_d A` of box `b` turned by `rot`, seen along the unit flow direction `u`: each
/// face pair's area times `|n · u|`, m².
pub fn box_drag_area(b: &BoxParams, rot: &UnitQuaternion<f64>, u: &Vector3<f64>) -> f64 {
    let area = b.width * b.height * (rot * Vector3::x()).dot(u).abs()
        + b.length * b.height * (rot * Vector3::y()).dot(u).abs()
        + b.length * b.width * (rot * Vector3::z()).dot(u).abs();
    BOX_DRAG_COEFFICIENT * area
}

/// Hover-induced velocity `√(T / (2 ρ π R²))`, m/s (0 for non-positive thrust).
pub fn induced_velocity(thrust: f64, air_density: f64, radius: f64) -> f64 {
    if thrust <= 0.0 {
        return 0.0;
    }
    (thrust / (2.0 * air_density * std::f64::consts::PI * radius * radius)).sqrt()
}

/// Jet axial speed `u(s, r)`, m/s, at `s` m downstream and `r` m off the axis (0 upstream).
pub fn jet_speed(v_h: f64, radius: f64, spread: f64, s: f64, r: f64) -> f64 {
    if s < 0.0 || v_h <= 0.0 {
        return 0.0;
    }
    let b = radius + spread * s;
    2.0 * v_h * radius / b * (-(r / b).powi(2)).exp()
}

/// The Cheeseman–Bennett factor, the one formula the world applies and the controller's fault
/// watch predicts with.
pub use hydrus_core::model::ground_effect_factor;

/// Patches per face along the box's (x, y, z) axes.
const PATCHES: [usize; 3] = [12, 3, 3];

/// Drag of one rotor jet on a box.
#[derive(Debug, Clone, Copy)]
pub struct Jet {
    /// Rotor centre, world, m.
    pub origin: Vector3<f64>,
    /// Unit flow direction (opposite to the thrust axis), world.
    pub direction: Vector3<f64>,
    /// Rotor thrust, N.
    pub thrust: f64,
}

/// Parameters of the downwash model.
#[derive(Debug, Clone, Copy)]
pub struct DownwashModel {
    /// Rotor radius R, m.
    pub radius: f64,
    /// Jet spreading rate k.
    pub spread: f64,
    /// Air density ρ, kg/m³.
    pub air_density: f64,
    /// Box face drag coefficient C_d.
    pub drag_coefficient: f64,
    /// Gain (0 disables).
    pub gain: f64,
}

impl DownwashModel {
    /// Total force (world, N) and torque about the box centre (world, N·m) of the jets on a box
    /// with centre `centre`, orientation `rot` and half extents `half`.
    pub fn box_load(
        &self,
        jets: &[Jet],
        centre: &Vector3<f64>,
        rot: &UnitQuaternion<f64>,
        half: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let mut force = Vector3::zeros();
        let mut torque = Vector3::zeros();
        if self.gain == 0.0 {
            return (force, torque);
        }
        let axes = [rot * Vector3::x(), rot * Vector3::y(), rot * Vector3::z()];
        for jet in jets {
            let v_h = induced_velocity(jet.thrust, self.air_density, self.radius);
            if v_h == 0.0 {
                continue;
            }
            // Skip a jet that cannot reach the box: beyond 4 widths the profile is < 1e-7.
            let reach = half.norm();
            let d = centre - jet.origin;
            let s_c = d.dot(&jet.direction);
            if s_c + reach < 0.0 {
                continue;
            }
            let r_c = (d - jet.direction * s_c).norm();
            let b_max = self.radius + self.spread * (s_c + reach).max(0.0);
            if r_c - reach > 4.0 * b_max {
                continue;
            }
            for face in 0..3 {
                let (ua, ub) = ((face + 1) % 3, (face + 2) % 3);
                let (na, nb) = (PATCHES[ua], PATCHES[ub]);
                let area = 4.0 * half[ua] * half[ub] / (na * nb) as f64;
                let face_reach = half[ua].hypot(half[ub]);
                for sign in [-1.0, 1.0] {
                    let normal = axes[face] * sign;
                    let cos = normal.dot(&jet.direction);
                    if cos > -1e-3 {
                        continue; // the flow leaves this face or grazes it (< 0.1 % of a head-on load)
                    }
                    let face_centre = centre + normal * half[face];
                    let df = face_centre - jet.origin;
                    let s_f = df.dot(&jet.direction);
                    let r_f = (df - jet.direction * s_f).norm();
                    // Largest downstream distance on the face: exact for a parallelogram.
                    let s_max = s_f
                        + half[ua] * axes[ua].dot(&jet.direction).abs()
                        + half[ub] * axes[ub].dot(&jet.direction).abs();
                    let b_f = self.radius + self.spread * s_max.max(0.0);
                    if s_max < 0.0 || r_f - face_reach > 4.0 * b_f {
                        continue; // this face is out of the jet
                    }
                    for ia in 0..na {
                        let a = (2.0 * (ia as f64 + 0.5) / na as f64 - 1.0) * half[ua];
                        for ib in 0..nb {
                            let b = (2.0 * (ib as f64 + 0.5) / nb as f64 - 1.0) * half[ub];
                            let p = face_centre + axes[ua] * a + axes[ub] * b;
                            let d = p - jet.origin;
                            let s = d.dot(&jet.direction);
                            let r = (d - jet.direction * s).norm();
                            let u = jet_speed(v_h, self.radius, self.spread, s, r);
                            if u == 0.0 {
                                continue;
                            }
                            let f = jet.direction
                                * (0.5
                                    * self.air_density
                                    * self.drag_coefficient
                                    * u
                                    * u
                                    * area
                                    * -cos);
                            force += f;
                            torque += (p - centre).cross(&f);
                        }
                    }
                }
            }
        }
        (force * self.gain, torque * self.gain)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn jet_conserves_momentum_flux() {
        // ρ ∫ u² 2πr dr = T at every distance downstream.
        let (rho, radius, k, thrust) = (1.225, 0.1778, 0.1, 9.0);
        let v_h = induced_velocity(thrust, rho, radius);
        for s in [0.0, 0.2, 1.0, 3.0] {
            let n = 20_000;
            let r_max = 6.0 * (radius + k * s);
            let dr = r_max / n as f64;
            let flux: f64 = (0..n)
                .map(|i| {
                    let r = (i as f64 + 0.5) * dr;
                    rho * jet_speed(v_h, radius, k, s, r).powi(2)
                        * 2.0
                        * std::f64::consts::PI
                        * r
                        * dr
                })
                .sum();
            assert_relative_eq!(flux, thrust, max_relative = 1e-6);
        }
    }

    #[test]
    fn ground_effect_follows_cheeseman_bennett_and_clips() {
        let r = 0.2;
        assert_relative_eq!(
            ground_effect_factor(0.4, r, 0.5),
            1.0 / (1.0 - (0.2f64 / 1.6).powi(2))
        );
        assert_relative_eq!(ground_effect_factor(0.01, r, 0.5), 4.0 / 3.0);
        assert!(ground_effect_factor(100.0, r, 0.5) - 1.0 < 1e-5);
    }

    #[test]
    fn patch_sum_matches_a_fine_integral_over_the_top_face() {
        // A rotor 0.5 m above the centre of a flat box: load = ½ ρ C_d ∫ u² dA over the top face.
        let m = DownwashModel {
            radius: 0.1778,
            spread: 0.1,
            air_density: 1.225,
            drag_coefficient: 1.05,
            gain: 1.0,
        };
        let half = Vector3::new(0.54, 0.13, 0.13);
        let centre = Vector3::new(0.54, 0.0, 0.13);
        let jet =
            Jet { origin: Vector3::new(0.6, 0.05, 0.76), direction: -Vector3::z(), thrust: 9.0 };
        let (f, t) = m.box_load(&[jet], &centre, &UnitQuaternion::identity(), &half);
        let v_h = induced_velocity(9.0, 1.225, 0.1778);
        let n = 400;
        let mut exact = 0.0;
        let mut moment_x = 0.0;
        for i in 0..n {
            for j in 0..n {
                let x = (i as f64 + 0.5) / n as f64 * 1.08;
                let y = ((j as f64 + 0.5) / n as f64 - 0.5) * 0.26;
                let r = ((x - 0.6).powi(2) + (y - 0.05).powi(2)).sqrt();
                let u = jet_speed(v_h, 0.1778, 0.1, 0.5, r);
                let df = 0.5 * 1.225 * 1.05 * u * u * (1.08 / n as f64) * (0.26 / n as f64);
                exact += df;
                moment_x += -y * df;
            }
        }
        assert!(f.x.abs() < 1e-12 && f.y.abs() < 1e-12);
        assert_relative_eq!(-f.z, exact, max_relative = 0.03);
        assert_relative_eq!(t.x, moment_x, max_relative = 0.1);
        let off = DownwashModel { gain: 0.0, ..m };
        assert_eq!(
            off.box_load(&[jet], &centre, &UnitQuaternion::identity(), &half).0,
            Vector3::zeros()
        );
    }
}
