//! Robots from URDF: [`robot_from_urdf`] reads a multilink robot written by the convention of
//! `docs/architecture.md` §13, parsed by the `urdf-rs` crate.
//!
//! The convention:
//! - the links of the chain joined by `revolute` (or `continuous`) joints about their z axes,
//!   every joint's origin `(l, 0, 0)` in its parent's frame with no rotation (one link length
//!   `l` for all); the chain starts at the one link no revolute joint is the child of;
//! - everything fixed to a chain link (`fixed` joints, to any depth) is lumped into it: masses
//!   add, the centre of mass is the mass-weighted mean, inertias are moved to it with the
//!   parallel-axis theorem after rotating each child's inertia into the link's axes;
//! - among a link's fixed descendants, the one named `thrust{k}` (k = 1 … n, the lab's names)
//!   is rotor k's frame: its origin is the thrust point, its z axis the thrust direction (it
//!   must be the link's z);
//! - the fixed descendants named `end_effector1` (of the first link) and `end_effector2` (of
//!   the last) are the end-effector sphere centres: their inertial is the end effector's mass
//!   (not lumped into the link: the model adds it back), a `sphere` collision their radius;
//!   their positions give the arm length, angle and height, which must mirror each other;
//! - what URDF does not hold (thrust limits, the drag-moment rate, rotor and guard radii, leg
//!   length, the baselink, gravity, the spheres' friction) comes from `base`, and so do the
//!   rotor spin directions (URDF has no element for them).
//!
//! Another URDF's names for the rotor and end-effector frames map onto these with
//! [`UrdfNames`] ([`robot_from_urdf_with`]).
//!
//! Errors name the element and the attribute: `link 'link3': inertial/mass`.

use std::collections::HashMap;

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::error::{HydrusError, Result, one_line};
use crate::model::{Body, inertia_matrix, merge};
use crate::params::{EndEffectorParams, LinkParams, Params, RobotParams};

/// The names of the frames the convention reads (the lab's by default); a TOML of them maps
/// another URDF's names: `rotor = "prop_{k}"`, `end_effectors = ["gripper_l", "gripper_r"]`.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UrdfNames {
    /// Rotor k's frame, with `{k}` standing for k = 1 … n (default `thrust{k}`).
    pub rotor: String,
    /// The end-effector links on the first and on the last link of the chain (default
    /// `end_effector1`, `end_effector2`).
    pub end_effectors: [String; 2],
}

impl Default for UrdfNames {
    fn default() -> Self {
        Self {
            rotor: "thrust{k}".into(),
            end_effectors: ["end_effector1".into(), "end_effector2".into()],
        }
    }
}

impl UrdfNames {
    /// Checks the names: the rotor's has one `{k}`, the end effectors' differ and none is empty.
    pub fn validate(&self) -> Result<()> {
        if self.rotor.matches("{k}").count() != 1 {
            return Err(invalid(
                "names.rotor".into(),
                format!("{:?}", self.rotor),
                "needs one {k}",
            ));
        }
        let [a, b] = &self.end_effectors;
        if a.is_empty() || b.is_empty() || a == b {
            return Err(invalid(
                "names.end_effectors".into(),
                format!("{:?}", self.end_effectors),
                "must be two different, non-empty link names",
            ));
        }
        Ok(())
    }

    /// Rotor k's frame name (k from 1).
    fn rotor_name(&self, k: usize) -> String {
        self.rotor.replace("{k}", &k.to_string())
    }

    /// Whether `name` is the frame of some rotor.
    fn is_rotor(&self, name: &str) -> bool {
        let (pre, post) = self.rotor.split_once("{k}").unwrap_or((&self.rotor, ""));
        name.strip_prefix(pre)
            .and_then(|r| r.strip_suffix(post))
            .is_some_and(|k| !k.is_empty() && k.bytes().all(|c| c.is_ascii_digit()))
    }
}

/// How far a joint origin may be from the convention (m, rad) before it is refused.
const TOLERANCE: f64 = 1e-9;

fn invalid(field: String, value: impl std::fmt::Display, reason: &str) -> HydrusError {
    HydrusError::invalid(&field, value, reason)
}

fn finite3(field: String, v: &[f64; 3]) -> Result<Vector3<f64>> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(Vector3::from(*v))
    } else {
        Err(invalid(field, format!("{v:?}"), "must be finite"))
    }
}

/// The pose of a URDF origin: (rotation, translation).
fn pose(what: &str, p: &urdf_rs::Pose) -> Result<(Matrix3<f64>, Vector3<f64>)> {
    let xyz = finite3(format!("{what}: origin/xyz"), &p.xyz)?;
    let rpy = finite3(format!("{what}: origin/rpy"), &p.rpy)?;
    Ok((*Rotation3::from_euler_angles(rpy.x, rpy.y, rpy.z).matrix(), xyz))
}

/// A link's own inertial as a [`Body`] in the link frame.
fn inertial_body(link: &urdf_rs::Link) -> Result<Body> {
    let what = format!("link '{}'", link.name);
    let i = &link.inertial;
    let mass = i.mass.value;
    if !(mass.is_finite() && mass >= 0.0) {
        return Err(invalid(format!("{what}: inertial/mass"), mass, "must be finite and >= 0"));
    }
    let t = &i.inertia;
    let tensor = [t.ixx, t.iyy, t.izz, t.ixy, t.ixz, t.iyz];
    if !tensor.iter().all(|x| x.is_finite()) || t.ixx < 0.0 || t.iyy < 0.0 || t.izz < 0.0 {
        return Err(invalid(
            format!("{what}: inertial/inertia"),
            format!("{tensor:?}"),
            "must be finite with ixx, iyy, izz >= 0",
        ));
    }
    let (rot, origin) = pose(&format!("{what}: inertial"), &i.origin)?;
    Ok(Body { mass, com: origin, inertia: rot * inertia_matrix(&tensor) * rot.transpose() })
}

/// `b` in its parent's frame, the child frame at (`rot`, `offset`) in the parent.
fn moved(b: &Body, rot: &Matrix3<f64>, offset: &Vector3<f64>) -> Body {
    Body { mass: b.mass, com: rot * b.com + offset, inertia: rot * b.inertia * rot.transpose() }
}

fn add(acc: Option<Body>, b: Body) -> Option<Body> {
    if b.mass == 0.0 {
        return acc;
    }
    Some(match acc {
        Some(a) if a.mass > 0.0 => merge(&a, &b),
        _ => b,
    })
}

/// What is fixed to one chain link, in its frame.
#[derive(Default)]
struct Lumped {
    body: Option<Body>,
    /// Frame name → (rotation, position) in the link frame, for every fixed descendant.
    frames: HashMap<String, (Matrix3<f64>, Vector3<f64>)>,
    /// End-effector frames: (mass, sphere radius) of their own link.
    ee: HashMap<String, (f64, Option<f64>)>,
}

fn sphere_radius(link: &urdf_rs::Link) -> Option<f64> {
    link.collision.iter().find_map(|c| match c.geometry {
        urdf_rs::Geometry::Sphere { radius } => Some(radius),
        _ => None,
    })
}

/// Reads a robot from URDF `text`; `base` gives what URDF does not hold (see the module docs;
/// its link count must match the URDF's chain; `None`: the HYDRUS preset of that many links,
/// [`RobotParams::hydrus`]).
///
/// Errors: [`HydrusError::InvalidParams`] naming the element and the attribute for a document
/// that is not URDF, a branch or a missing chain, a joint off the convention, missing, negative
/// or non-finite values, a missing or unknown rotor frame, end effectors that do not mirror.
pub fn robot_from_urdf(text: &str, base: Option<&RobotParams>) -> Result<RobotParams> {
    robot_from_urdf_with(text, base, &UrdfNames::default())
}

/// [`robot_from_urdf`] with the frames named by `names`.
pub fn robot_from_urdf_with(
    text: &str,
    base: Option<&RobotParams>,
    names: &UrdfNames,
) -> Result<RobotParams> {
    names.validate()?;
    let robot = urdf_rs::read_from_string(text)
        .map_err(|e| invalid("urdf".into(), "<document>", &one_line(&e.to_string())))?;
    if robot.links.is_empty() {
        return Err(invalid("urdf".into(), "<document>", "holds no <link>: not a URDF robot"));
    }
    let links: HashMap<&str, &urdf_rs::Link> =
        robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    let mut parent_of: HashMap<&str, &str> = HashMap::new();
    for j in &robot.joints {
        for (end, name) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !links.contains_key(name.as_str()) {
                return Err(invalid(
                    format!("joint '{}': {end}/link", j.name),
                    format!("{name:?}"),
                    "names no link of the document",
                ));
            }
        }
        if let Some(other) = parent_of.insert(&j.child.link, &j.parent.link) {
            return Err(invalid(
                format!("joint '{}': child/link", j.name),
                format!("{:?}", j.child.link),
                &format!("already the child of '{other}' (a link has one parent)"),
            ));
        }
        children.entry(j.parent.link.as_str()).or_default().push(j);
    }
    let turns = |j: &urdf_rs::Joint| {
        matches!(j.joint_type, urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous)
    };
    // The chain: from the link no revolute joint ends at, one revolute child at a time.
    let revolute_children: Vec<&str> =
        robot.joints.iter().filter(|j| turns(j)).map(|j| j.child.link.as_str()).collect();
    let roots: Vec<&str> = robot
        .joints
        .iter()
        .filter(|j| turns(j) && !revolute_children.contains(&j.parent.link.as_str()))
        .map(|j| j.parent.link.as_str())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let [root] = roots[..] else {
        return Err(invalid(
            "joint".into(),
            format!("{} chain starts {roots:?}", roots.len()),
            "expected one chain of revolute joints",
        ));
    };
    if let Some(j) = robot.joints.iter().find(|j| j.child.link == root) {
        return Err(invalid(
            format!("joint '{}': child/link", j.name),
            format!("{root:?}"),
            "is the chain's first link: the joints close a loop",
        ));
    }
    let mut chain = vec![root];
    let mut joints: Vec<&urdf_rs::Joint> = Vec::new();
    loop {
        let last = *chain.last().expect("the chain has its root");
        let next: Vec<&&urdf_rs::Joint> =
            children.get(last).map(|v| v.iter().filter(|j| turns(j)).collect()).unwrap_or_default();
        match next[..] {
            [] => break,
            [j] => {
                joints.push(j);
                chain.push(j.child.link.as_str());
            }
            _ => {
                return Err(invalid(
                    format!("link '{last}'"),
                    format!("{} revolute children", next.len()),
                    "is a branch: the robot must be one chain",
                ));
            }
        }
    }
    let n = chain.len();
    let preset;
    let base = match base {
        Some(b) => b,
        None => {
            preset = RobotParams::hydrus(n, true)?;
            &preset
        }
    };
    if n != base.n_links() {
        return Err(invalid(
            "link".into(),
            n,
            &format!("the chain has {n} links, the base robot {}", base.n_links()),
        ));
    }
    let (length, (joint_min, joint_max, joint_effort, joint_velocity)) = chain_joints(&joints)?;
    // Lump every chain link's fixed descendants.
    let lumped: Vec<Lumped> =
        chain.iter().map(|name| lump(name, &links, &children, names)).collect::<Result<_>>()?;
    let mut out = base.clone();
    out.link_length = length;
    out.joint_min = joint_min;
    out.joint_max = joint_max;
    out.joint_effort = joint_effort;
    out.joint_velocity = joint_velocity;
    for (i, (name, l)) in chain.iter().zip(&lumped).enumerate() {
        let what = format!("link '{name}'");
        let body = l.body.clone().ok_or_else(|| {
            invalid(
                format!("{what}: inertial/mass"),
                0,
                "the link and its fixed parts weigh nothing",
            )
        })?;
        let rotor = names.rotor_name(i + 1);
        let (rot, p) = l.frames.get(&rotor).ok_or_else(|| {
            invalid(format!("{what}: {rotor}"), "missing", "every link needs its rotor frame")
        })?;
        if (rot.column(2) - Vector3::z()).norm() > TOLERANCE {
            return Err(invalid(format!("link '{rotor}'"), "tilted", "must thrust along z"));
        }
        if let Some(extra) = l.frames.keys().find(|k| names.is_rotor(k) && **k != rotor) {
            return Err(invalid(
                format!("{what}: {extra}"),
                "unknown rotor",
                &format!("link {} carries rotor {}", i + 1, i + 1),
            ));
        }
        let m = body.inertia;
        out.links[i] = LinkParams {
            name: (*name).to_string(),
            mass: body.mass,
            com: body.com.into(),
            inertia: [m[(0, 0)], m[(1, 1)], m[(2, 2)], m[(0, 1)], m[(0, 2)], m[(1, 2)]],
            rotor: (*p).into(),
            rotor_direction: base.links[i].rotor_direction,
        };
    }
    out.end_effector = end_effectors(&lumped, out.link_length, base, names)?;
    out.validate()?;
    Ok(out)
}

/// The link length and the joint limits (lower, upper, effort, velocity) of the chain's
/// joints: each about z, at `(l, 0, 0)` of its parent with no rotation, one `l` and one set of
/// limits for all.
fn chain_joints(joints: &[&urdf_rs::Joint]) -> Result<(f64, (f64, f64, f64, f64))> {
    // Joints: about z, origin (l, 0, 0), no rotation; one l.
    let mut length = None::<f64>;
    let mut limits = None::<(f64, f64, f64, f64)>;
    for j in joints {
        let what = format!("joint '{}'", j.name);
        let axis = finite3(format!("{what}: axis/xyz"), &j.axis.xyz)?;
        if (axis - Vector3::z()).norm() > TOLERANCE {
            return Err(invalid(format!("{what}: axis/xyz"), format!("{axis:?}"), "must be 0 0 1"));
        }
        let (rot, xyz) = pose(&what, &j.origin)?;
        if (rot - Matrix3::identity()).norm() > TOLERANCE
            || xyz.y.abs() > TOLERANCE
            || xyz.z.abs() > TOLERANCE
        {
            return Err(invalid(
                format!("{what}: origin"),
                format!("xyz {:?} rpy {:?}", j.origin.xyz.0, j.origin.rpy.0),
                "must be (l, 0, 0) with no rotation: the links lie in one plane",
            ));
        }
        match length {
            Some(l) if (l - xyz.x).abs() > TOLERANCE => {
                return Err(invalid(
                    format!("{what}: origin/xyz"),
                    xyz.x,
                    &format!("every link must be as long as the first, {l} m"),
                ));
            }
            _ => length = Some(xyz.x),
        }
        let lim = &j.limit;
        let these = (lim.lower, lim.upper, lim.effort, lim.velocity);
        if let Some(first) = limits
            && first != these
        {
            return Err(invalid(
                format!("{what}: limit"),
                format!("{these:?}"),
                &format!("every joint must have the first one's limits {first:?}"),
            ));
        }
        limits = Some(these);
    }
    match (length, limits) {
        (Some(l), Some(lim)) => Ok((l, lim)),
        _ => Err(invalid("joint".into(), 0, "needs at least one joint")),
    }
}

/// The fixed descendants of chain link `name`, in its frame.
fn lump(
    name: &str,
    links: &HashMap<&str, &urdf_rs::Link>,
    children: &HashMap<&str, Vec<&urdf_rs::Joint>>,
    names: &UrdfNames,
) -> Result<Lumped> {
    let mut out = Lumped { body: add(None, inertial_body(links[name])?), ..Default::default() };
    let mut stack: Vec<(&str, Matrix3<f64>, Vector3<f64>)> =
        vec![(name, Matrix3::identity(), Vector3::zeros())];
    while let Some((at, rot, pos)) = stack.pop() {
        for j in children.get(at).into_iter().flatten() {
            if !matches!(j.joint_type, urdf_rs::JointType::Fixed) {
                continue;
            }
            let (r, t) = pose(&format!("joint '{}'", j.name), &j.origin)?;
            let (crot, cpos) = (rot * r, rot * t + pos);
            let child = links[j.child.link.as_str()];
            let body = moved(&inertial_body(child)?, &crot, &cpos);
            if names.end_effectors.contains(&child.name) {
                out.ee.insert(child.name.clone(), (body.mass, sphere_radius(child)));
            } else {
                out.body = add(out.body.take(), body);
            }
            out.frames.insert(child.name.clone(), (crot, cpos));
            stack.push((j.child.link.as_str(), crot, cpos));
        }
    }
    Ok(out)
}

/// The end effectors from the frames `names.end_effectors` (on the first and the last link).
fn end_effectors(
    lumped: &[Lumped],
    length: f64,
    base: &RobotParams,
    names: &UrdfNames,
) -> Result<Option<EndEffectorParams>> {
    let [head_name, tail_name] = &names.end_effectors;
    let (head, tail) = (&lumped[0], &lumped[lumped.len() - 1]);
    let found = (head.frames.get(head_name), tail.frames.get(tail_name));
    let ((_, h), (_, t)) = match found {
        (None, None) => return Ok(None),
        (Some(h), Some(t)) => (h, t),
        _ => {
            return Err(invalid(
                format!("link '{head_name}'/'{tail_name}'"),
                "one of two",
                &format!(
                    "both end effectors or neither ({head_name} on the first link, {tail_name} \
                     on the last)"
                ),
            ));
        }
    };
    let (mass, radius) = head.ee[head_name];
    let (tail_mass, tail_radius) = tail.ee[tail_name];
    // The head arm along (-cos a, sin a) from the origin, the tail's along (cos a, sin a) from
    // the far end, both at the same height.
    let arm = (h.x.hypot(h.y), (t.x - length).hypot(t.y));
    let angle = h.y.atan2(-h.x);
    let mirrored = (arm.0 - arm.1).abs() < TOLERANCE
        && (angle - t.y.atan2(t.x - length)).abs() < TOLERANCE
        && (h.z - t.z).abs() < TOLERANCE
        && (mass - tail_mass).abs() < TOLERANCE
        && radius == tail_radius;
    if !mirrored {
        return Err(invalid(
            format!("link '{tail_name}'"),
            format!("{t:?}"),
            &format!("must mirror {head_name} (arm, angle, height, mass, sphere)"),
        ));
    }
    let defaults = base.end_effector.clone().unwrap_or_default();
    Ok(Some(EndEffectorParams {
        arm_length: arm.0,
        arm_angle: angle,
        height: h.z,
        sphere_radius: radius.unwrap_or(defaults.sphere_radius),
        mass,
        friction: defaults.friction,
    }))
}
