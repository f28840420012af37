//! Robot and box parameters: typed, validated, serde-(de)serialisable (TOML and JSON).
//!
//! The defaults are the lab's HYDRUS quad `default_mode_201907` (every inertial element of its
//! URDF lumped per link, docs/physics.md §2.2) plus the paper's two end effectors as
//! assumed in docs/physics.md §2.4. The same values ship as `python/hydrus_pivot/data/*.toml`; a test
//! checks that both agree.

use serde::{Deserialize, Serialize};
use std::f64::consts::FRAC_PI_2;

use crate::error::{HydrusError, Result, check_finite, check_non_negative, check_positive};

mod protocol;
pub use protocol::{FieldRange, Params, merge, range_table_names, ranges_of};

/// Standard gravity used by the lab's model code, m/s².
pub const GRAVITY: f64 = 9.80665;

/// One link of the chain, lumped: the link body plus everything rigidly fixed to it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkParams {
    /// Human-readable name (e.g. `link1`).
    pub name: String,
    /// Lumped mass, kg.
    pub mass: f64,
    /// Lumped centre of mass in the link frame, m.
    pub com: [f64; 3],
    /// Inertia about `com`, link axes, as `[ixx, iyy, izz, ixy, ixz, iyz]` (tensor entries), kg·m².
    pub inertia: [f64; 6],
    /// Rotor thrust point in the link frame, m (thrust along the link's +z).
    pub rotor: [f64; 3],
    /// Rotor spin direction σ (±1); the yaw drag moment is `σ · m_f_rate · F`.
    pub rotor_direction: f64,
}

/// The end effectors on the head and tail links (same on both, mirrored).
///
/// The paper gives no dimensions; these are documented assumptions (docs/physics.md §2.4): a rigid arm
/// from the free end of the head (tail) link, carrying a 6-axis FT sensor and a soft sphere at
/// its tip. The head arm points along `(-cos a, sin a)` in link 1's frame from its origin, the tail
/// arm along `(cos a, sin a)` in link n's frame from its far end, where `a = arm_angle`; positive
/// angles turn both arms towards the inside of a chain bent by positive joint angles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EndEffectorParams {
    /// Horizontal arm length from the link's free end to the sphere centre, m.
    pub arm_length: f64,
    /// Arm direction in the link plane relative to the link axis, rad (0: continuing outwards).
    pub arm_angle: f64,
    /// Height of the sphere centre above the link frame's x–y plane, m (negative: below).
    pub height: f64,
    /// Radius of the soft contact sphere, m.
    pub sphere_radius: f64,
    /// Mass of arm, FT sensor and sphere, lumped at the sphere centre, kg.
    pub mass: f64,
    /// Sphere–box friction coefficient μ_ee (the value the simulator uses).
    pub friction: f64,
}

impl Default for EndEffectorParams {
    fn default() -> Self {
        Self {
            arm_length: 0.10,
            arm_angle: 0.0,
            // Legs of 0.19 m put the link plane at 0.19 m on the ground; -0.06 m puts the sphere
            // centres at the mid-height (0.13 m) of the paper's 0.26 m box lying flat.
            height: -0.06,
            sphere_radius: 0.03,
            mass: 0.12,
            friction: 1.0,
        }
    }
}

/// Parameters of a HYDRUS-type planar multilink robot with `n = links.len()` links.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotParams {
    /// Joint-to-joint link length `l`, m.
    pub link_length: f64,
    /// Per-link lumped bodies, head (link 1) to tail (link n); `n >= 3`.
    pub links: Vec<LinkParams>,
    /// Rotor drag-moment rate κ, m (N·m of yaw moment per N of thrust, times σ).
    pub m_f_rate: f64,
    /// Gravitational acceleration, m/s².
    pub gravity: f64,
    /// Minimum rotor thrust, N.
    pub thrust_min: f64,
    /// Maximum rotor thrust, N.
    pub thrust_max: f64,
    /// Lower joint limit, rad (same for every joint).
    pub joint_min: f64,
    /// Upper joint limit, rad.
    pub joint_max: f64,
    /// Joint servo effort limit, N·m.
    pub joint_effort: f64,
    /// Joint servo velocity limit, rad/s.
    pub joint_velocity: f64,
    /// Baselink (flight controller link) as a 1-based link number (2 on HYDRUS: `fc` on link2).
    pub baselink: usize,
    /// Radius of each rotor guard in the link plane, m.
    pub rotor_guard_radius: f64,
    /// Propeller radius, m (14-inch props); used by downwash and ground effect.
    pub rotor_radius: f64,
    /// Landing-leg length below the link plane, m (the link plane height when standing).
    pub leg_length: f64,
    /// The two end effectors; `None` (no `[end_effector]` table) removes them.
    #[serde(default)]
    pub end_effector: Option<EndEffectorParams>,
}

/// Link modules of the lab's `default_mode_201907` quad, lumped per link (docs/physics.md §2.2).
fn lab_link(index: usize) -> LinkParams {
    let (name, mass, com, inertia, dir) = match index {
        1 => (
            "link1",
            1.04512,
            [0.320356013, 2.25332976e-05, -0.0129951785],
            [0.00352839413, 0.0229094849, 0.0224011133, 6.5750661e-06, -0.00135618, 1.91025405e-06],
            -1.0,
        ),
        2 => (
            "link2",
            0.69665,
            [0.308199132, 3.38046365e-05, 0.0131316756],
            [
                0.00326052759,
                0.0273240173,
                0.0270125117,
                7.25808955e-06,
                -0.002529592,
                2.55144646e-06,
            ],
            1.0,
        ),
        3 => (
            "link3",
            0.88773,
            [0.211170231, 0.000842091627, 0.000601398849],
            [
                0.00304369943,
                0.0310367757,
                0.0302216328,
                9.9759306e-05,
                -0.00320995815,
                2.29637712e-05,
            ],
            -1.0,
        ),
        _ => (
            "link4",
            1.0951,
            [0.26698143, 4.30097708e-05, -0.0160186942],
            [
                0.0041201592,
                0.0268076039,
                0.0257474877,
                -5.85856647e-07,
                0.000354562098,
                3.7040055e-06,
            ],
            1.0,
        ),
    };
    LinkParams {
        name: name.to_string(),
        mass,
        com,
        inertia,
        rotor: [0.3, 0.0, 0.013],
        rotor_direction: dir,
    }
}

impl Default for RobotParams {
    fn default() -> Self {
        Self::hydrus(4, true).expect("the quad preset is valid")
    }
}

impl RobotParams {
    /// The HYDRUS preset with `n_links` links built from the lab's link modules.
    ///
    /// `n_links = 4` is the lab's quad exactly. Other sizes keep the head module (link1, battery),
    /// the baselink module (link2, flight controller) and the tail module (link4, battery), and
    /// repeat the general module (link3) in between; rotor directions alternate −, +, −, +, …
    /// (`n_links` must be even for the drag moments to cancel at equal thrust).
    pub fn hydrus(n_links: usize, end_effectors: bool) -> Result<Self> {
        if n_links < 3 {
            return Err(HydrusError::invalid("n_links", n_links, "must be >= 3"));
        }
        let mut links = Vec::with_capacity(n_links);
        for i in 1..=n_links {
            let module = match i {
                1 => 1,
                2 => 2,
                _ if i == n_links => 4,
                _ => 3,
            };
            let mut link = lab_link(module);
            link.name = format!("link{i}");
            link.rotor_direction = if i % 2 == 1 { -1.0 } else { 1.0 };
            links.push(link);
        }
        let params = Self {
            link_length: 0.6,
            links,
            m_f_rate: -0.0172,
            gravity: GRAVITY,
            thrust_min: 1.0,
            thrust_max: 20.0,
            joint_min: -FRAC_PI_2,
            joint_max: FRAC_PI_2,
            joint_effort: 10.0,
            joint_velocity: 0.5,
            baselink: 2,
            rotor_guard_radius: 0.2,
            rotor_radius: 0.1778,
            leg_length: 0.19,
            end_effector: end_effectors.then(EndEffectorParams::default),
        };
        params.validate()?;
        Ok(params)
    }

    /// Number of links n.
    pub fn n_links(&self) -> usize {
        self.links.len()
    }

    /// Number of joints n − 1.
    pub fn n_joints(&self) -> usize {
        self.links.len().saturating_sub(1)
    }

    /// The regular-polygon shape, every joint at 2π/n rad (the robot's rest shape and the
    /// default wherever no joint vector is given), clamped into the joint limits.
    pub fn default_shape(&self) -> Vec<f64> {
        let q =
            (std::f64::consts::TAU / self.n_links() as f64).clamp(self.joint_min, self.joint_max);
        vec![q; self.n_joints()]
    }
}

impl Params for RobotParams {
    const NAME: &'static str = "RobotParams";
    const COMPLETE_DOCUMENTS: bool = true;
    const OPTIONAL_PARTS: &'static [&'static str] = &["end_effector"];

    fn validate(&self) -> Result<()> {
        self.check_ranges()?;
        let n = self.links.len();
        if n < 3 {
            return Err(HydrusError::invalid("links", format!("{n} links"), "need at least 3"));
        }
        for (i, link) in self.links.iter().enumerate() {
            let f = |name: &str| format!("links[{i}].{name}");
            check_positive(&f("mass"), link.mass)?;
            for (k, v) in link.com.iter().enumerate() {
                check_finite(&format!("links[{i}].com[{k}]"), *v)?;
            }
            for (k, v) in link.rotor.iter().enumerate() {
                check_finite(&format!("links[{i}].rotor[{k}]"), *v)?;
            }
            for (k, v) in link.inertia.iter().enumerate() {
                check_finite(&format!("links[{i}].inertia[{k}]"), *v)?;
            }
            if !inertia_is_positive_definite(&link.inertia) {
                return Err(HydrusError::invalid(
                    f("inertia"),
                    format!("{:?}", link.inertia),
                    "must be a positive-definite tensor [ixx, iyy, izz, ixy, ixz, iyz]",
                ));
            }
            if link.rotor_direction != 1.0 && link.rotor_direction != -1.0 {
                return Err(HydrusError::invalid(
                    f("rotor_direction"),
                    link.rotor_direction,
                    "must be +1 or -1",
                ));
            }
        }
        if self.thrust_min >= self.thrust_max {
            return Err(HydrusError::invalid(
                "thrust_min",
                self.thrust_min,
                format!("must be < thrust_max = {}", self.thrust_max),
            ));
        }
        check_finite("joint_min", self.joint_min)?;
        check_finite("joint_max", self.joint_max)?;
        if self.joint_min >= self.joint_max {
            return Err(HydrusError::invalid(
                "joint_min",
                self.joint_min,
                format!("must be < joint_max = {}", self.joint_max),
            ));
        }
        if self.baselink < 1 || self.baselink > n {
            return Err(HydrusError::invalid(
                "baselink",
                self.baselink,
                format!("must be a link number in 1..={n}"),
            ));
        }
        if let Some(ee) = &self.end_effector {
            check_non_negative("end_effector.arm_length", ee.arm_length)?;
            check_finite("end_effector.arm_angle", ee.arm_angle)?;
            check_finite("end_effector.height", ee.height)?;
            check_positive("end_effector.sphere_radius", ee.sphere_radius)?;
            check_non_negative("end_effector.mass", ee.mass)?;
            check_positive("end_effector.friction", ee.friction)?;
        }
        Ok(())
    }
}

/// The box to pivot (paper Sec. VII-C), lying along +x with its pivot edge at x = 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BoxParams {
    /// Length along the box axis (the paper's "height" 1.08 m when upright), m.
    pub length: f64,
    /// Width across the grasped side faces (y), m.
    pub width: f64,
    /// Thickness in the pivot plane (z when lying flat), m.
    pub height: f64,
    /// Mass, kg (uniform density: CoM at the geometric centre).
    pub mass: f64,
    /// Box–ground Coulomb friction coefficient μ.
    pub mu: f64,
    /// Grasp point's distance from the far end along the box axis, m (at mid-thickness).
    pub grasp_from_end: f64,
}

impl Default for BoxParams {
    fn default() -> Self {
        Self::paper()
    }
}

impl BoxParams {
    /// The paper's box: 1.08 × 0.26 × 0.26 m, 1.06 kg; μ = 0.5, grasped 0.05 m from the far end.
    pub fn paper() -> Self {
        Self { length: 1.08, width: 0.26, height: 0.26, mass: 1.06, mu: 0.5, grasp_from_end: 0.05 }
    }
}

impl Params for BoxParams {
    const NAME: &'static str = "BoxParams";
    const COMPLETE_DOCUMENTS: bool = true;

    fn validate(&self) -> Result<()> {
        self.check_ranges()?;
        if self.grasp_from_end <= 0.0 || self.grasp_from_end >= self.length {
            return Err(HydrusError::invalid(
                "grasp_from_end",
                self.grasp_from_end,
                format!("must lie inside (0, length = {})", self.length),
            ));
        }
        Ok(())
    }
}

/// Positive definiteness of a symmetric 3×3 tensor by Sylvester's criterion.
fn inertia_is_positive_definite(i: &[f64; 6]) -> bool {
    let [xx, yy, zz, xy, xz, yz] = *i;
    let m1 = xx;
    let m2 = xx * yy - xy * xy;
    let m3 = xx * (yy * zz - yz * yz) - xy * (xy * zz - yz * xz) + xz * (xy * yz - yy * xz);
    m1 > 0.0 && m2 > 0.0 && m3 > 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bad_range_row_is_named() {
        let bad = |text: &str| protocol::parse_ranges(text).unwrap_err();
        assert!(bad("X = [[\"a\", 2.0, 1.0, \"m\"]]").contains("X[0]"));
        assert!(bad("X = [[\"a\", 1.0, 2.0, \"m\"], [\"b\", 1.0]]").contains("X[1]"));
        assert!(bad("X = 3").contains("X is no list"));
        let ok = protocol::parse_ranges("X = [[\"a\", 0, 1e4, \"N\"]]").unwrap();
        assert_eq!(
            ok["X"][0],
            FieldRange { field: "a".into(), lo: 0.0, hi: 1e4, unit: "N".into() }
        );
    }

    #[test]
    fn defaults_validate_and_round_trip_through_toml_and_json() {
        for p in [
            RobotParams::default(),
            RobotParams::hydrus(6, true).unwrap(),
            RobotParams::hydrus(4, false).unwrap(),
        ] {
            assert_eq!(RobotParams::from_toml(&p.to_toml().unwrap()).unwrap(), p);
            assert_eq!(RobotParams::from_json(&p.to_json()).unwrap(), p);
        }
        let b = BoxParams::paper();
        assert_eq!(BoxParams::from_toml(&b.to_toml().unwrap()).unwrap(), b);
    }

    #[test]
    fn shipped_toml_files_equal_the_rust_defaults() {
        let quad = include_str!("../../../python/hydrus_pivot/data/hydrus_quad.toml");
        assert_eq!(RobotParams::from_toml(quad).unwrap(), RobotParams::hydrus(4, true).unwrap());
        let hexa = include_str!("../../../python/hydrus_pivot/data/hydrus_hexa.toml");
        assert_eq!(RobotParams::from_toml(hexa).unwrap(), RobotParams::hydrus(6, true).unwrap());
        let paper_box = include_str!("../../../python/hydrus_pivot/data/box_paper.toml");
        assert_eq!(BoxParams::from_toml(paper_box).unwrap(), BoxParams::paper());
    }

    #[test]
    fn validation_names_the_field() {
        let mut p = RobotParams::default();
        p.links[1].mass = -1.0;
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("links[1].mass"), "{e}");
        let mut p = RobotParams::default();
        p.links[2].inertia = [1.0, 1.0, 1.0, 2.0, 0.0, 0.0];
        assert!(p.validate().unwrap_err().to_string().contains("links[2].inertia"));
        let p = RobotParams { thrust_min: 30.0, ..Default::default() };
        assert!(p.validate().unwrap_err().to_string().contains("thrust_min"));
        let mut p = RobotParams::default();
        p.links[0].com[1] = f64::NAN;
        assert!(p.validate().unwrap_err().to_string().contains("links[0].com[1]"));
        let mut p = RobotParams::default();
        p.links.truncate(2);
        assert!(p.validate().unwrap_err().to_string().contains("links"));
    }

    #[test]
    fn wrong_array_length_in_toml_names_the_path() {
        let mut doc: toml::Table =
            toml::from_str(&RobotParams::default().to_toml().unwrap()).unwrap();
        let link = doc["links"].as_array_mut().unwrap()[1].as_table_mut().unwrap();
        link.insert("com".into(), toml::Value::Array(vec![0.3.into(), 0.0.into()]));
        let e = RobotParams::from_toml(&toml::to_string(&doc).unwrap()).unwrap_err().to_string();
        assert!(e.contains("links[1].com"), "{e}");
        let e = RobotParams::from_toml("link_lenght = 0.6").unwrap_err().to_string();
        assert!(e.contains("link_lenght"), "unknown keys are rejected by name: {e}");
    }
}
