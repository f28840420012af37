//! The recorded run: a struct of arrays, one row per recorded step.

use crate::convert::xyzw;
use crate::world::RobotView;

/// One recorded signal: `data` holds `rows × Π shape` values, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Name (the key at the Python edge).
    pub name: String,
    /// Shape of one row (empty for a scalar per row).
    pub shape: Vec<usize>,
    /// Values, row-major.
    pub data: Vec<f64>,
}

impl Column {
    fn width(&self) -> usize {
        self.shape.iter().product()
    }
}

/// Time series of a run (world frame, SI units; quaternions `[x, y, z, w]`).
///
/// Columns (per row): `time`; `link_position` (n, 3), `link_quaternion` (n, 4),
/// `link_velocity` (n, 3), `link_angular_velocity` (n, 3) of the link frames;
/// `robot_position`, `robot_velocity` (3) of the robot's centre of mass; `joint_angle`,
/// `joint_rate`, `joint_torque` (n − 1); `thrust_cmd`, `thrust`, `ground_effect` (n);
/// `ee_force`, `ee_torque` (2, 3) contact wrench on the spheres; `ground_force`, `ground_point`
/// (3) on the box; `robot_box_force` (3) from other robot parts; `robot_ground_force` (3);
/// `ft_head`, `ft_tail` (6) sensor readings (force, torque; sensor frame); `box_position` (3),
/// `box_quaternion` (4), `box_velocity`, `box_angular_velocity` (3), `box_angle`;
/// `downwash_force`, `downwash_torque` (3); `mocap_position` (3), `mocap_quaternion` (4),
/// `imu_gyro`, `imu_accel` (3), `encoder` (n − 1).
#[derive(Debug, Clone, Default)]
pub struct Trajectory {
    columns: Vec<Column>,
    rows: usize,
    has_box: bool,
    /// Scratch row of `record`.
    row: Vec<f64>,
}

/// Columns that exist only in a world with a box.
const BOX_COLUMNS: [&str; 9] = [
    "ground_force",
    "ground_point",
    "box_position",
    "box_quaternion",
    "box_velocity",
    "box_angular_velocity",
    "box_angle",
    "downwash_force",
    "downwash_torque",
];

impl PartialEq for Trajectory {
    fn eq(&self, other: &Self) -> bool {
        // The scratch row is not part of the value.
        self.columns == other.columns && self.rows == other.rows && self.has_box == other.has_box
    }
}

impl Trajectory {
    /// An empty trajectory for a robot with `n` links (with or without a box).
    pub fn new(n: usize, has_box: bool, capacity: usize) -> Self {
        let j = n - 1;
        let spec: Vec<(&str, Vec<usize>)> = vec![
            ("time", vec![]),
            ("link_position", vec![n, 3]),
            ("link_quaternion", vec![n, 4]),
            ("link_velocity", vec![n, 3]),
            ("link_angular_velocity", vec![n, 3]),
            ("robot_position", vec![3]),
            ("robot_velocity", vec![3]),
            ("joint_angle", vec![j]),
            ("joint_rate", vec![j]),
            ("joint_torque", vec![j]),
            ("thrust_cmd", vec![n]),
            ("thrust", vec![n]),
            ("ground_effect", vec![n]),
            ("ee_force", vec![2, 3]),
            ("ee_torque", vec![2, 3]),
            ("ground_force", vec![3]),
            ("ground_point", vec![3]),
            ("robot_box_force", vec![3]),
            ("robot_ground_force", vec![3]),
            ("ft_head", vec![6]),
            ("ft_tail", vec![6]),
            ("box_position", vec![3]),
            ("box_quaternion", vec![4]),
            ("box_velocity", vec![3]),
            ("box_angular_velocity", vec![3]),
            ("box_angle", vec![]),
            ("downwash_force", vec![3]),
            ("downwash_torque", vec![3]),
            ("mocap_position", vec![3]),
            ("mocap_quaternion", vec![4]),
            ("imu_gyro", vec![3]),
            ("imu_accel", vec![3]),
            ("encoder", vec![j]),
            ("payload_attached", vec![]),
        ];
        let columns = spec
            .into_iter()
            .filter(|(name, _)| has_box || !BOX_COLUMNS.contains(name))
            .map(|(name, shape)| {
                let w: usize = shape.iter().product();
                Column {
                    name: name.to_string(),
                    shape,
                    data: Vec::with_capacity(w.max(1) * capacity),
                }
            })
            .collect();
        Self { columns, rows: 0, has_box, row: Vec::with_capacity(256) }
    }

    /// The recording so far, handed over; an empty one with the same columns takes its place.
    pub fn take(&mut self) -> Self {
        let columns = self
            .columns
            .iter()
            .map(|c| Column { name: c.name.clone(), shape: c.shape.clone(), data: Vec::new() })
            .collect();
        let fresh = Self { columns, rows: 0, has_box: self.has_box, row: Vec::with_capacity(256) };
        std::mem::replace(self, fresh)
    }

    /// Adds one scalar column per name, prefixed `ctrl_` (controller signals).
    pub fn add_signal_columns(&mut self, names: &[&str]) {
        for name in names {
            self.columns.push(Column {
                name: format!("ctrl_{name}"),
                shape: vec![],
                data: Vec::new(),
            });
        }
    }

    /// Appends controller signal values to the last `values.len()` columns.
    pub fn record_signals(&mut self, values: &[f64]) {
        let start = self.columns.len() - values.len();
        for (col, v) in self.columns[start..].iter_mut().zip(values) {
            col.data.push(*v);
        }
    }

    /// Number of recorded rows.
    pub fn len(&self) -> usize {
        self.rows
    }

    /// `true` when nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    /// All columns in a fixed order.
    pub fn columns(&self) -> &[Column] {
        &self.columns
    }

    /// The columns, by value (hands the data over without a copy).
    pub fn into_columns(self) -> Vec<Column> {
        self.columns
    }

    /// The column called `name`.
    pub fn column(&self, name: &str) -> Option<&Column> {
        self.columns.iter().find(|c| c.name == name)
    }

    /// Appends the current state of one robot and its world (the box, the ground) as one row.
    pub fn record(&mut self, w: &RobotView<'_>) {
        // The row is assembled in a buffer kept between calls (no allocation per row), then
        // split into the columns.
        let mut row = std::mem::take(&mut self.row);
        row.clear();
        let n = w.model().n_links();
        row.push(w.time());
        (0..n).for_each(|i| row.extend(w.link_pose(i).0.iter()));
        (0..n).for_each(|i| row.extend(xyzw(&w.link_pose(i).1)));
        (0..n).for_each(|i| row.extend(w.link_twist(i).0.iter()));
        (0..n).for_each(|i| row.extend(w.link_twist(i).1.iter()));
        let (_, com, vcom) = w.robot_com();
        row.extend(com.iter());
        row.extend(vcom.iter());
        row.extend(w.joint_truth().iter().map(|(q, _)| *q));
        row.extend(w.joint_truth().iter().map(|(_, qd)| *qd));
        let (cmd, torque) = w.last_command();
        row.extend(torque);
        row.extend(cmd);
        let (thrust, ge) = w.rotor_thrust();
        row.extend(thrust);
        row.extend(ge);
        let c = w.contacts();
        for k in 0..2 {
            row.extend(c.ee_force[k].iter());
        }
        for k in 0..2 {
            row.extend(c.ee_torque[k].iter());
        }
        if self.has_box {
            row.extend(c.ground_force.iter());
            row.extend(c.ground_point.iter());
        }
        row.extend(c.robot_box_force.iter());
        row.extend(c.robot_ground_force.iter());
        let s = w.sensors();
        for ft in &s.ft {
            row.extend(ft.force.iter());
            row.extend(ft.torque.iter());
        }
        if let Some(b) = w.box_state() {
            row.extend(b.position.iter());
            row.extend(xyzw(&b.orientation));
            row.extend(b.velocity.iter());
            row.extend(b.angular_velocity.iter());
            row.push(w.box_angle().unwrap_or(f64::NAN));
            let (f, t) = w.world().downwash();
            row.extend(f.iter());
            row.extend(t.iter());
        }
        row.extend(s.mocap.position.iter());
        row.extend(xyzw(&s.mocap.orientation));
        row.extend(s.imu.gyro.iter());
        row.extend(s.imu.accel.iter());
        row.extend(&s.joint_angle);
        row.push(if w.payload_attached() { 1.0 } else { 0.0 });
        let mut at = 0;
        for col in self.columns.iter_mut().filter(|c| !c.name.starts_with("ctrl_")) {
            let wdt = col.width().max(1);
            col.data.extend_from_slice(&row[at..at + wdt]);
            at += wdt;
        }
        assert_eq!(at, row.len(), "recorded row layout matches the columns");
        self.row = row;
        self.rows += 1;
    }
}
