//! Fault injection (docs/physics.md §15): what breaks on real robots, scheduled like the
//! world's events, seeded and deterministic. A [`Fault`] is a kind with its settings, a start
//! time and, for the faults that end, a duration; the world applies it in the stage it breaks
//! (the rotors, the servos, the sensors, the command path). Detection and responses belong to
//! the controller, which sees only its sensors.
//!
//! Kinds (rotors counted from 0, rotor i on link i; FT sensor 0 the head's, 1 the tail's):
//!
//! | kind | settings | effect while active |
//! |---|---|---|
//! | `rotor` | `rotor`, `efficiency` k ∈ [0, 1], `ramp` s (0: a step) | thrust and drag × k (reached over `ramp`) |
//! | `rotor_stuck` | `rotor`, `thrust` N | the rotor gives `thrust` whatever it is told |
//! | `motor_lag` | `rotor`, `time_constant` s | the rotor's first-order lag has this time constant |
//! | `mocap_dropout` | | no new motion-capture sample (the last one is held) |
//! | `mocap_latency` | `latency` s | each sample arrives `latency` late |
//! | `mocap_outlier` | `jump` m, `rate` 1/s | samples jump by `jump` in a random direction, at `rate` |
//! | `ft_bias` | `sensor`, `force` [N; 3] | the reading is offset by `force` (sensor frame) |
//! | `ft_drift` | `sensor`, `rate` [N/s; 3] | the offset grows at `rate` from the start |
//! | `ft_spike` | `sensor`, `magnitude` N, `rate` 1/s | one-step spikes of `magnitude`, random direction |
//! | `ft_saturation` | `sensor`, `limit` N | each force component clipped to ±`limit` |
//! | `ft_dropout` | `sensor` | the reading holds its last value |
//! | `gyro_bias` | `bias` [rad/s; 3] | the gyro reads `bias` more |
//! | `encoder_bias` | `joint`, `bias` rad | the encoder reads `bias` more |
//! | `servo_stall` | `joint` | the servo holds the angle it had at the start, whatever it is told |
//! | `servo_compliance` | `joint`, `factor` ∈ [0, 1] | the servo's position gains × `factor` |
//! | `command_latency` | `latency` s | the actuators get each command `latency` late |
//! | `wind` | `mean` [m/s; 3], `gust` σ m/s, `scale` m (10) | drag of the wind on the links and the box |
//! | `slippery_floor` | `mu`, patch centre `x`, `y` m (0, 0), half sizes `half_x` (0.1), `half_y` (1) m | contacts with the ground inside the patch have friction `mu` (× the other body's) |
//!
//! The floor is the scene's: in a world of several robots the slippery floor of robot 0's
//! faults is the one that acts (as robot 0's wind is the one on the box).

use nalgebra::Vector3;
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde_json::Value;

use hydrus_core::control::{Command, MocapSample, Wrench};
use hydrus_core::error::{HydrusError, Result};

/// The random stream of fault `index` (its own stream, apart from the sensors').
const STREAM_BASE: u64 = 1000;

/// The longest latency a fault may add, s.
const MAX_LATENCY: f64 = 1.0;

/// What a fault breaks and how (the table in the module docs; units there).
#[derive(Debug, Clone, PartialEq)]
pub enum FaultKind {
    /// A weak rotor.
    Rotor {
        /// The rotor.
        rotor: usize,
        /// Its thrust and drag as a fraction of the healthy ones, 1.
        efficiency: f64,
        /// Time to reach `efficiency` from 1, s (0: at once).
        ramp: f64,
    },
    /// A rotor stuck at one thrust.
    RotorStuck {
        /// The rotor.
        rotor: usize,
        /// The thrust it gives, N.
        thrust: f64,
    },
    /// A slower motor.
    MotorLag {
        /// The rotor.
        rotor: usize,
        /// Its first-order lag, s.
        time_constant: f64,
    },
    /// No new motion-capture sample.
    MocapDropout,
    /// Late motion-capture samples.
    MocapLatency {
        /// The delay, s.
        latency: f64,
    },
    /// Motion-capture outliers.
    MocapOutlier {
        /// The jump of a sample's position, m.
        jump: f64,
        /// How often, 1/s.
        rate: f64,
    },
    /// An FT offset.
    FtBias {
        /// The sensor (0 head, 1 tail).
        sensor: usize,
        /// The offset, sensor frame, N.
        force: Vector3<f64>,
    },
    /// A drifting FT offset.
    FtDrift {
        /// The sensor.
        sensor: usize,
        /// The offset's growth, sensor frame, N/s.
        rate: Vector3<f64>,
    },
    /// FT spikes.
    FtSpike {
        /// The sensor.
        sensor: usize,
        /// A spike's size, N.
        magnitude: f64,
        /// How often, 1/s.
        rate: f64,
    },
    /// A saturating FT sensor.
    FtSaturation {
        /// The sensor.
        sensor: usize,
        /// The largest force component it reads, N.
        limit: f64,
    },
    /// An FT sensor that holds its last reading.
    FtDropout {
        /// The sensor.
        sensor: usize,
    },
    /// A gyro offset.
    GyroBias {
        /// The offset, baselink frame, rad/s.
        bias: Vector3<f64>,
    },
    /// An encoder offset.
    EncoderBias {
        /// The joint.
        joint: usize,
        /// The offset, rad.
        bias: f64,
    },
    /// A servo that holds its angle.
    ServoStall {
        /// The joint.
        joint: usize,
    },
    /// A softer servo.
    ServoCompliance {
        /// The joint.
        joint: usize,
        /// The factor on its position gains, 1.
        factor: f64,
    },
    /// Late commands.
    CommandLatency {
        /// The delay, s.
        latency: f64,
    },
    /// Wind on the robot's links and the box: a mean and Dryden-like gusts.
    Wind {
        /// The mean wind, world, m/s.
        mean: Vector3<f64>,
        /// The gusts' standard deviation per axis, m/s.
        gust: f64,
        /// The gusts' length scale, m (their correlation time is scale / airspeed).
        scale: f64,
    },
    /// A slippery patch of floor (by default under the pivot edge of the default layout).
    SlipperyFloor(FloorPatch),
}

/// A rectangle of the floor (world x, y) with its own friction coefficient.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorPatch {
    /// The patch's friction coefficient (combined with the other body's by multiplication, as
    /// the floor's own is), 1.
    pub mu: f64,
    /// Centre, world x and y, m.
    pub centre: [f64; 2],
    /// Half sizes along x and y, m.
    pub half_size: [f64; 2],
}

impl FloorPatch {
    /// Whether the point (world x, y, m) lies on the patch.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        (x - self.centre[0]).abs() <= self.half_size[0]
            && (y - self.centre[1]).abs() <= self.half_size[1]
    }
}

/// The physics hook of a slippery floor: a contact manifold between the ground collider and
/// another one whose contact points' centroid lies on the patch gets the friction
/// `patch.mu × the other collider's` (the floor's own multiplies the same way). Rapier's
/// friction is one per manifold, so a manifold is on the patch or off it as a whole. Rapier
/// calls it only for the ground's contacts, and only once `World::add_fault` has flagged the
/// ground for it (a slippery floor added): a world without one pays nothing.
pub(crate) struct FloorHook {
    /// The ground collider.
    pub(crate) ground: rapier3d_f64::prelude::ColliderHandle,
    /// The patch active this step, if any.
    pub(crate) patch: Option<FloorPatch>,
}

impl rapier3d_f64::prelude::PhysicsHooks for FloorHook {
    fn modify_solver_contacts(&self, c: &mut rapier3d_f64::prelude::ContactModificationContext) {
        let Some(patch) = self.patch else { return };
        let other = if c.collider1 == self.ground {
            c.collider2
        } else if c.collider2 == self.ground {
            c.collider1
        } else {
            return;
        };
        let n = c.solver_contacts.len();
        if n == 0 {
            return;
        }
        // Inside the hook the anchors are world points.
        let (x, y) = c.solver_contacts.iter().fold((0.0, 0.0), |(x, y), sc| {
            let p = (sc.anchor1 + sc.anchor2) * 0.5;
            (x + p.x / n as f64, y + p.y / n as f64)
        });
        if patch.contains(x, y) {
            *c.friction = patch.mu * c.colliders[other].friction();
        }
    }
}

impl FaultKind {
    /// The kind's name as the specs write it.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Rotor { .. } => "rotor",
            Self::RotorStuck { .. } => "rotor_stuck",
            Self::MotorLag { .. } => "motor_lag",
            Self::MocapDropout => "mocap_dropout",
            Self::MocapLatency { .. } => "mocap_latency",
            Self::MocapOutlier { .. } => "mocap_outlier",
            Self::FtBias { .. } => "ft_bias",
            Self::FtDrift { .. } => "ft_drift",
            Self::FtSpike { .. } => "ft_spike",
            Self::FtSaturation { .. } => "ft_saturation",
            Self::FtDropout { .. } => "ft_dropout",
            Self::GyroBias { .. } => "gyro_bias",
            Self::EncoderBias { .. } => "encoder_bias",
            Self::ServoStall { .. } => "servo_stall",
            Self::ServoCompliance { .. } => "servo_compliance",
            Self::CommandLatency { .. } => "command_latency",
            Self::Wind { .. } => "wind",
            Self::SlipperyFloor(_) => "slippery_floor",
        }
    }
}

/// Every kind's name and the settings it takes (besides `kind`, `start`, `duration`).
pub const KINDS: [(&str, &[&str]); 18] = [
    ("rotor", &["rotor", "efficiency", "ramp"]),
    ("rotor_stuck", &["rotor", "thrust"]),
    ("motor_lag", &["rotor", "time_constant"]),
    ("mocap_dropout", &[]),
    ("mocap_latency", &["latency"]),
    ("mocap_outlier", &["jump", "rate"]),
    ("ft_bias", &["sensor", "force"]),
    ("ft_drift", &["sensor", "rate"]),
    ("ft_spike", &["sensor", "magnitude", "rate"]),
    ("ft_saturation", &["sensor", "limit"]),
    ("ft_dropout", &["sensor"]),
    ("gyro_bias", &["bias"]),
    ("encoder_bias", &["joint", "bias"]),
    ("servo_stall", &["joint"]),
    ("servo_compliance", &["joint", "factor"]),
    ("command_latency", &["latency"]),
    ("wind", &["mean", "gust", "scale"]),
    ("slippery_floor", &["mu", "x", "y", "half_x", "half_y"]),
];

/// One scheduled fault.
#[derive(Debug, Clone, PartialEq)]
pub struct Fault {
    /// What breaks.
    pub kind: FaultKind,
    /// When, s.
    pub start: f64,
    /// For how long, s (`None`: to the end of the run).
    pub duration: Option<f64>,
}

impl Fault {
    /// Whether the fault acts at time `t`, s.
    pub fn active(&self, t: f64) -> bool {
        t >= self.start && self.duration.is_none_or(|d| t < self.start + d)
    }

    /// The fault of a spec (a JSON object: `kind`, `start`, optional `duration` and the kind's
    /// settings) for a robot with `n` rotors; errors name `field` and the key.
    ///
    /// # Errors
    /// [`HydrusError::InvalidParams`] for an unknown kind or key, a missing or non-finite
    /// value, or one out of its range (an efficiency outside [0, 1], a negative duration, a
    /// rotor, sensor or joint that does not exist).
    pub fn from_value(v: &Value, n: usize, field: &str) -> Result<Self> {
        let obj = v.as_object().ok_or_else(|| {
            HydrusError::invalid(field, v, "expected an object with `kind` and `start`")
        })?;
        let kind = obj.get("kind").and_then(Value::as_str).ok_or_else(|| {
            HydrusError::invalid(format!("{field}.kind"), "None", "expected a fault kind")
        })?;
        let Some((_, keys)) = KINDS.iter().find(|(k, _)| *k == kind) else {
            let all: Vec<&str> = KINDS.iter().map(|(k, _)| *k).collect();
            return Err(HydrusError::invalid(
                format!("{field}.kind"),
                kind,
                format!("expected one of {}", all.join(", ")),
            ));
        };
        for key in obj.keys() {
            if !["kind", "start", "duration"].contains(&key.as_str())
                && !keys.contains(&key.as_str())
            {
                return Err(HydrusError::invalid(
                    format!("{field}.{key}"),
                    &obj[key],
                    format!("not a setting of `{kind}` (it takes: {})", keys.join(", ")),
                ));
            }
        }
        let r = Reader { obj, field };
        let start = r.number("start", 0.0, 1e6)?;
        let duration = match obj.get("duration") {
            None | Some(Value::Null) => None,
            Some(_) => Some(r.number("duration", 0.0, 1e6)?),
        };
        let joints = n.saturating_sub(1);
        let kind = match kind {
            "rotor" => FaultKind::Rotor {
                rotor: r.index("rotor", n)?,
                efficiency: r.number("efficiency", 0.0, 1.0)?,
                ramp: r.optional("ramp", 0.0, 0.0, 1e3)?,
            },
            "rotor_stuck" => FaultKind::RotorStuck {
                rotor: r.index("rotor", n)?,
                thrust: r.number("thrust", 0.0, 1e3)?,
            },
            "motor_lag" => FaultKind::MotorLag {
                rotor: r.index("rotor", n)?,
                time_constant: r.number("time_constant", 0.0, 10.0)?,
            },
            "mocap_dropout" => FaultKind::MocapDropout,
            "mocap_latency" => {
                FaultKind::MocapLatency { latency: r.number("latency", 0.0, MAX_LATENCY)? }
            }
            "mocap_outlier" => FaultKind::MocapOutlier {
                jump: r.number("jump", 0.0, 10.0)?,
                rate: r.number("rate", 0.0, 1e3)?,
            },
            "ft_bias" => {
                FaultKind::FtBias { sensor: r.index("sensor", 2)?, force: r.vector("force", 1e3)? }
            }
            "ft_drift" => {
                FaultKind::FtDrift { sensor: r.index("sensor", 2)?, rate: r.vector("rate", 1e3)? }
            }
            "ft_spike" => FaultKind::FtSpike {
                sensor: r.index("sensor", 2)?,
                magnitude: r.number("magnitude", 0.0, 1e3)?,
                rate: r.number("rate", 0.0, 1e3)?,
            },
            "ft_saturation" => FaultKind::FtSaturation {
                sensor: r.index("sensor", 2)?,
                limit: r.number("limit", 0.0, 1e4)?,
            },
            "ft_dropout" => FaultKind::FtDropout { sensor: r.index("sensor", 2)? },
            "gyro_bias" => FaultKind::GyroBias { bias: r.vector("bias", 10.0)? },
            "encoder_bias" => FaultKind::EncoderBias {
                joint: r.index("joint", joints)?,
                bias: r.number("bias", -1.0, 1.0)?,
            },
            "servo_stall" => FaultKind::ServoStall { joint: r.index("joint", joints)? },
            "servo_compliance" => FaultKind::ServoCompliance {
                joint: r.index("joint", joints)?,
                factor: r.number("factor", 0.0, 1.0)?,
            },
            "wind" => FaultKind::Wind {
                mean: r.vector("mean", 30.0)?,
                gust: r.number("gust", 0.0, 20.0)?,
                scale: r.optional("scale", 10.0, 0.1, 1e3)?,
            },
            "slippery_floor" => FaultKind::SlipperyFloor(FloorPatch {
                mu: r.number("mu", 0.0, 3.0)?,
                centre: [r.optional("x", 0.0, -1e3, 1e3)?, r.optional("y", 0.0, -1e3, 1e3)?],
                half_size: [
                    r.optional("half_x", 0.1, 1e-3, 1e3)?,
                    r.optional("half_y", 1.0, 1e-3, 1e3)?,
                ],
            }),
            _ => FaultKind::CommandLatency { latency: r.number("latency", 0.0, MAX_LATENCY)? },
        };
        Ok(Self { kind, start, duration })
    }
}

/// Reads the settings of one spec, each error naming `field.key`.
struct Reader<'a> {
    obj: &'a serde_json::Map<String, Value>,
    field: &'a str,
}

impl Reader<'_> {
    fn name(&self, key: &str) -> String {
        format!("{}.{key}", self.field)
    }

    fn number(&self, key: &str, lo: f64, hi: f64) -> Result<f64> {
        let v = self
            .obj
            .get(key)
            .ok_or_else(|| HydrusError::invalid(self.name(key), "None", "required"))?;
        let x = v
            .as_f64()
            .ok_or_else(|| HydrusError::invalid(self.name(key), v, "expected a number"))?;
        if !(x.is_finite() && (lo..=hi).contains(&x)) {
            return Err(HydrusError::invalid(
                self.name(key),
                x,
                format!("must be in [{lo}, {hi}]"),
            ));
        }
        Ok(x)
    }

    fn optional(&self, key: &str, default: f64, lo: f64, hi: f64) -> Result<f64> {
        if self.obj.get(key).is_none_or(Value::is_null) {
            Ok(default)
        } else {
            self.number(key, lo, hi)
        }
    }

    fn index(&self, key: &str, count: usize) -> Result<usize> {
        let v = self
            .obj
            .get(key)
            .ok_or_else(|| HydrusError::invalid(self.name(key), "None", "required"))?;
        match v.as_u64() {
            Some(i) if (i as usize) < count => Ok(i as usize),
            _ => Err(HydrusError::invalid(
                self.name(key),
                v,
                format!("expected an index below {count}"),
            )),
        }
    }

    fn vector(&self, key: &str, bound: f64) -> Result<Vector3<f64>> {
        let v = self
            .obj
            .get(key)
            .ok_or_else(|| HydrusError::invalid(self.name(key), "None", "required"))?;
        let xs: Option<Vec<f64>> =
            v.as_array().map(|a| a.iter().filter_map(Value::as_f64).collect());
        match xs {
            Some(xs) if xs.len() == 3 && xs.iter().all(|x| x.is_finite() && x.abs() <= bound) => {
                Ok(Vector3::new(xs[0], xs[1], xs[2]))
            }
            _ => Err(HydrusError::invalid(
                self.name(key),
                v,
                format!("expected 3 finite numbers within ±{bound}"),
            )),
        }
    }
}

/// The faults of one robot and what they keep between steps.
#[derive(Debug, Clone, Default)]
pub(crate) struct FaultSet {
    faults: Vec<(Fault, FaultState)>,
}

/// What one fault keeps between steps.
#[derive(Debug, Clone, Default)]
struct FaultState {
    rng: Option<ChaCha8Rng>,
    /// Motion-capture samples (or commands) waiting out a latency, oldest first.
    queue: std::collections::VecDeque<(f64, MocapSample)>,
    commands: std::collections::VecDeque<(f64, Command)>,
    /// The FT reading held by a dropout.
    held: Option<Wrench>,
    /// The angle a stalled servo holds, rad.
    stall_angle: Option<f64>,
    /// When the last motion-capture sample came, s (the outliers' rate is per second of them).
    last_sample: Option<f64>,
    /// The wind's gust, world, m/s.
    gust: Vector3<f64>,
}

impl FaultSet {
    /// Adds `fault`, number `index` of the world (its random stream) from the world seed `seed`.
    pub(crate) fn add(&mut self, fault: Fault, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(STREAM_BASE + self.faults.len() as u64);
        let state = FaultState { rng: Some(rng), ..FaultState::default() };
        self.faults.push((fault, state));
    }

    /// The faults, in the order they were added.
    pub(crate) fn faults(&self) -> impl Iterator<Item = &Fault> {
        self.faults.iter().map(|(f, _)| f)
    }

    /// The slippery floor patch active at `t`, if any (the first one added).
    pub(crate) fn floor_patch(&self, t: f64) -> Option<FloorPatch> {
        self.faults.iter().find_map(|(f, _)| match f.kind {
            FaultKind::SlipperyFloor(p) if f.active(t) => Some(p),
            _ => None,
        })
    }

    /// Whether there are none.
    pub(crate) fn is_empty(&self) -> bool {
        self.faults.is_empty()
    }

    /// The command the actuators get at `t`: `cmd` itself, or the one `latency` s old (the
    /// first command until then).
    pub(crate) fn delayed_command(&mut self, t: f64, cmd: &Command) -> Option<Command> {
        let (f, s) = self
            .faults
            .iter_mut()
            .find(|(f, _)| matches!(f.kind, FaultKind::CommandLatency { .. }) && f.active(t))?;
        let FaultKind::CommandLatency { latency } = f.kind else { return None };
        s.commands.push_back((t, cmd.clone()));
        while s.commands.len() > 1 && s.commands[1].0 <= t - latency + 1e-12 {
            s.commands.pop_front();
        }
        s.commands.front().map(|(_, c)| c.clone())
    }

    /// Rotor `i`'s thrust at `t` given the healthy `motor` thrust (N): (thrust factor on motor
    /// thrust and drag, a stuck thrust overriding it).
    pub(crate) fn rotor(&self, t: f64, i: usize) -> (f64, Option<f64>) {
        let mut k = 1.0;
        let mut stuck = None;
        for (f, _) in self.faults.iter().filter(|(f, _)| f.active(t)) {
            match f.kind {
                FaultKind::Rotor { rotor, efficiency, ramp } if rotor == i => {
                    let s = if ramp > 0.0 { ((t - f.start) / ramp).min(1.0) } else { 1.0 };
                    k *= 1.0 - (1.0 - efficiency) * s;
                }
                FaultKind::RotorStuck { rotor, thrust } if rotor == i => stuck = Some(thrust),
                _ => {}
            }
        }
        (k, stuck)
    }

    /// Rotor `i`'s lag time constant at `t`, if a fault sets it, s.
    pub(crate) fn motor_lag(&self, t: f64, i: usize) -> Option<f64> {
        self.faults.iter().find_map(|(f, _)| match f.kind {
            FaultKind::MotorLag { rotor, time_constant } if rotor == i && f.active(t) => {
                Some(time_constant)
            }
            _ => None,
        })
    }

    /// Servo `j` at `t` with the joint at `q` rad: (the angle it holds when stalled, the factor
    /// on its position gains).
    pub(crate) fn servo(&mut self, t: f64, j: usize, q: f64) -> (Option<f64>, f64) {
        let mut stall = None;
        let mut factor = 1.0;
        for (f, s) in &mut self.faults {
            match f.kind {
                FaultKind::ServoStall { joint } if joint == j => {
                    if f.active(t) {
                        stall = Some(*s.stall_angle.get_or_insert(q));
                    } else {
                        s.stall_angle = None;
                    }
                }
                FaultKind::ServoCompliance { joint, factor: k } if joint == j && f.active(t) => {
                    factor *= k;
                }
                _ => {}
            }
        }
        (stall, factor)
    }

    /// The motion-capture sample the robot gets at `t` when the system produced `sample` (with
    /// `fresh` whether it is new): `None` when no new sample arrives.
    pub(crate) fn mocap(
        &mut self,
        t: f64,
        dt: f64,
        fresh: bool,
        sample: MocapSample,
    ) -> Option<MocapSample> {
        let mut out = fresh.then_some(sample);
        for (f, s) in &mut self.faults {
            if !f.active(t) {
                continue;
            }
            match f.kind {
                FaultKind::MocapDropout => out = None,
                FaultKind::MocapLatency { latency } => {
                    if let Some(x) = out.take() {
                        s.queue.push_back((t, x));
                    }
                    while s.queue.front().is_some_and(|(t0, _)| *t0 <= t - latency + 1e-12) {
                        out = s.queue.pop_front().map(|(_, x)| x);
                    }
                }
                FaultKind::MocapOutlier { jump, rate } => {
                    if let (Some(x), Some(rng)) = (out.as_mut(), s.rng.as_mut()) {
                        // Each sample is an outlier with the chance of one in its period.
                        let period = s.last_sample.map_or(dt, |t0| t - t0);
                        s.last_sample = Some(t);
                        if rng.random::<f64>() < rate * period {
                            x.position += random_direction(rng) * jump;
                        }
                    }
                }
                _ => {}
            }
        }
        out
    }

    /// FT sensor `k`'s reading at `t` from the healthy `reading` (sensor frame).
    pub(crate) fn ft(&mut self, t: f64, dt: f64, k: usize, reading: Wrench) -> Wrench {
        let mut out = reading;
        for (f, s) in &mut self.faults {
            if !f.active(t) {
                if matches!(f.kind, FaultKind::FtDropout { sensor } if sensor == k) {
                    s.held = None;
                }
                continue;
            }
            match f.kind {
                FaultKind::FtBias { sensor, force } if sensor == k => out.force += force,
                FaultKind::FtDrift { sensor, rate } if sensor == k => {
                    out.force += rate * (t - f.start);
                }
                FaultKind::FtSpike { sensor, magnitude, rate } if sensor == k => {
                    if let Some(rng) = s.rng.as_mut()
                        && rng.random::<f64>() < rate * dt
                    {
                        out.force += random_direction(rng) * magnitude;
                    }
                }
                FaultKind::FtSaturation { sensor, limit } if sensor == k => {
                    out.force = out.force.map(|x| x.clamp(-limit, limit));
                }
                FaultKind::FtDropout { sensor } if sensor == k => {
                    out = *s.held.get_or_insert(out);
                }
                _ => {}
            }
        }
        out
    }

    /// The wind at `t` (the sum of the active wind faults), world, m/s; `None` without one.
    /// Each gust follows a first-order Gauss–Markov process per axis (the Dryden model's
    /// low-frequency shape): `g ← a g + σ √(1 − a²) n`, `a = exp(−V dt / L)` with the airspeed
    /// `V = max(|mean|, 1 m/s)`, so its standard deviation stays σ.
    pub(crate) fn wind(&mut self, t: f64, dt: f64) -> Option<Vector3<f64>> {
        let mut total: Option<Vector3<f64>> = None;
        for (f, s) in &mut self.faults {
            let FaultKind::Wind { mean, gust, scale } = f.kind else { continue };
            if !f.active(t) {
                continue;
            }
            let a = (-(mean.norm().max(1.0)) * dt / scale).exp();
            let k = gust * (1.0 - a * a).sqrt();
            if let Some(rng) = s.rng.as_mut() {
                let n = Vector3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
                s.gust = s.gust * a + n * k;
            }
            *total.get_or_insert_with(Vector3::zeros) += mean + s.gust;
        }
        total
    }

    /// The gyro's extra reading at `t`, rad/s.
    pub(crate) fn gyro_bias(&self, t: f64) -> Vector3<f64> {
        self.faults
            .iter()
            .filter(|(f, _)| f.active(t))
            .map(|(f, _)| match f.kind {
                FaultKind::GyroBias { bias } => bias,
                _ => Vector3::zeros(),
            })
            .sum()
    }

    /// Encoder `j`'s extra reading at `t`, rad.
    pub(crate) fn encoder_bias(&self, t: f64, j: usize) -> f64 {
        self.faults
            .iter()
            .filter(|(f, _)| f.active(t))
            .map(|(f, _)| match f.kind {
                FaultKind::EncoderBias { joint, bias } if joint == j => bias,
                _ => 0.0,
            })
            .sum()
    }
}

/// A uniformly random unit vector.
fn random_direction(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    let z: f64 = rng.random_range(-1.0..=1.0);
    let phi: f64 = rng.random_range(0.0..std::f64::consts::TAU);
    let r = (1.0 - z * z).max(0.0).sqrt();
    Vector3::new(r * phi.cos(), r * phi.sin(), z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn bad_specs_are_refused_naming_the_field() {
        let cases = [
            (json!({"kind": "laser", "start": 1.0}), "faults[0].kind"),
            (
                json!({"kind": "rotor", "rotor": 1, "efficiency": 1.5, "start": 1.0}),
                "faults[0].efficiency",
            ),
            (
                json!({"kind": "mocap_dropout", "start": 1.0, "duration": -0.1}),
                "faults[0].duration",
            ),
            (
                json!({"kind": "rotor", "rotor": 7, "efficiency": 0.5, "start": 1.0}),
                "faults[0].rotor",
            ),
            (
                json!({"kind": "ft_bias", "sensor": 0, "force": [0.5, 1.0], "start": 1.0}),
                "faults[0].force",
            ),
            (
                json!({"kind": "gyro_bias", "bias": [0.0, 0.0, 0.0], "start": 1.0, "wobble": 2}),
                "faults[0].wobble",
            ),
            (json!({"kind": "servo_stall", "joint": 0}), "faults[0].start"),
        ];
        for (spec, field) in cases {
            let err = Fault::from_value(&spec, 4, "faults[0]").unwrap_err().to_string();
            assert!(err.contains(field), "{spec}: {err}");
        }
        let nan = json!({"kind": "rotor", "rotor": 1, "efficiency": f64::NAN, "start": 1.0});
        assert!(Fault::from_value(&nan, 4, "f").is_err());
    }

    #[test]
    fn every_kind_parses_with_its_settings() {
        for (kind, keys) in KINDS {
            let mut spec = serde_json::Map::new();
            spec.insert("kind".into(), json!(kind));
            spec.insert("start".into(), json!(2.0));
            for key in keys {
                let v = match *key {
                    "force" | "rate" if kind.starts_with("ft_d") || kind == "ft_bias" => {
                        json!([0.1, 0.0, 0.0])
                    }
                    "bias" if kind == "gyro_bias" => json!([0.01, 0.0, 0.0]),
                    "mean" => json!([1.0, 0.0, 0.0]),
                    "rotor" | "sensor" | "joint" => json!(1),
                    _ => json!(0.5),
                };
                spec.insert((*key).into(), v);
            }
            let f = Fault::from_value(&Value::Object(spec), 4, "f").unwrap();
            assert_eq!(f.kind.name(), kind);
            assert!(!f.active(1.9) && f.active(2.0));
        }
    }
}
