//! Writing ROS 2 bags in MCAP: laser scans, odometry, the sensor mount and (optionally) the
//! ground-truth pose, the topics [`super`]'s reader takes back, with the message
//! definitions `ros2 bag`, Foxglove and `rosbags` need to read them on their own.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use grovemap::Pose2;

use super::cdr::{LaserScanMsg, StampedPose};
use super::encode::{
    POSE_STAMPED_TYPE, PlanarCovariance, encode_laser_scan, encode_odometry_with_covariance,
    encode_pose_stamped, encode_tf_message, schema_text,
};
use super::{BASE_FRAME, LASER_SCAN_TYPE, ODOM_FRAME, ODOMETRY_TYPE, TF_TYPE};
use crate::error::{Error, Result};

/// Topics and frames of a bag written by [`BagWriter`] (the defaults are the ROS
/// conventions, and what [`super`]'s reader looks for).
#[derive(Debug, Clone, PartialEq)]
pub struct BagTopics {
    /// The `sensor_msgs/msg/LaserScan` topic (default `/scan`).
    pub scan: String,
    /// The `nav_msgs/msg/Odometry` topic, `odom -> base_link` (default `/odom`).
    pub odometry: String,
    /// The `geometry_msgs/msg/PoseStamped` topic of the true pose of `base_link` in the world
    /// frame `map` (default `/ground_truth/pose`); the reader ignores it (not a pose source).
    pub ground_truth: String,
    /// The scanner's frame (default `laser`); `/tf_static` gives `base_link -> laser`.
    pub laser_frame: String,
}

impl Default for BagTopics {
    fn default() -> Self {
        Self {
            scan: "/scan".into(),
            odometry: "/odom".into(),
            ground_truth: "/ground_truth/pose".into(),
            laser_frame: "laser".into(),
        }
    }
}

/// The world frame of ground-truth poses.
pub const MAP_FRAME: &str = "map";

/// A ROS 2 bag being written as one MCAP file (CDR messages, `ros2msg` schemas, zstd
/// chunks, the `ros2` profile).
///
/// Messages are logged at their stamps; write them in time order. The file is only valid
/// after [`BagWriter::finish`] (it writes the summary and the footer).
///
/// ```
/// use grovemap::Pose2;
/// use grovemap_io::rosbag::{BagTopics, BagWriter, LaserScanMsg};
/// let mut w = BagWriter::new(std::io::Cursor::new(Vec::new()), BagTopics::default(),
///                            Pose2::new(0.2, 0.0, 0.0))?;
/// w.write_odometry(0.0, Pose2::new(0.0, 0.0, 0.0), 0.0, 0.0)?;
/// w.write_scan(&LaserScanMsg {
///     stamp_s: 0.0, frame_id: "laser".into(), angle_min_rad: -1.0, angle_max_rad: 1.0,
///     angle_increment_rad: 1.0, range_min_m: 0.05, range_max_m: 30.0,
///     ranges_m: vec![1.0, 2.0, f32::INFINITY],
/// }, 0.1)?;
/// let bytes = w.finish()?.into_inner();
/// assert_eq!(&bytes[..8], grovemap_io::rosbag::MCAP_MAGIC);
/// # Ok::<(), grovemap_io::Error>(())
/// ```
pub struct BagWriter<W: Write + Seek> {
    mcap: mcap::Writer<W>,
    topics: BagTopics,
    mount: Pose2,
    scan: u16,
    odometry: u16,
    tf_static: u16,
    /// The `PoseStamped` channels added so far, by topic.
    poses: BTreeMap<String, u16>,
    /// The `/tf` channel, added with the first transform.
    tf: Option<u16>,
    sequence: u32,
    static_written: bool,
}

impl<W: Write + Seek> std::fmt::Debug for BagWriter<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BagWriter")
            .field("topics", &self.topics)
            .field("mount", &self.mount)
            .field("messages", &self.sequence)
            .finish_non_exhaustive()
    }
}

fn bag_error(e: mcap::McapError) -> Error {
    Error::Invalid {
        what: "ROS 2 bag",
        message: format!("writing MCAP: {e}"),
    }
}

impl<W: Write + Seek> BagWriter<W> {
    /// Starts a bag on `w`: the schemas and channels of `topics`, the scanner mounted at
    /// `mount` (its pose in `base_link`, written once on `/tf_static` with the first message).
    ///
    /// Errors: writing to `w` fails.
    pub fn new(w: W, topics: BagTopics, mount: Pose2) -> Result<Self> {
        let options = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("grovemap-io ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd));
        let mut mcap = options.create(w).map_err(bag_error)?;
        let scan = add_channel(&mut mcap, &topics.scan, LASER_SCAN_TYPE, false)?;
        let odometry = add_channel(&mut mcap, &topics.odometry, ODOMETRY_TYPE, false)?;
        let tf_static = add_channel(&mut mcap, "/tf_static", TF_TYPE, true)?;
        Ok(Self {
            mcap,
            topics,
            mount,
            scan,
            odometry,
            tf_static,
            poses: BTreeMap::new(),
            tf: None,
            sequence: 0,
            static_written: false,
        })
    }

    /// The topics and frames.
    pub fn topics(&self) -> &BagTopics {
        &self.topics
    }

    /// Messages written so far.
    pub fn messages(&self) -> u32 {
        self.sequence
    }

    fn write(&mut self, channel: u16, stamp_s: f64, data: &[u8]) -> Result<()> {
        if !stamp_s.is_finite() || stamp_s < 0.0 {
            return Err(Error::Invalid {
                what: "ROS 2 bag",
                message: format!("a message stamped {stamp_s} s: stamps must be finite and >= 0"),
            });
        }
        if !self.static_written {
            self.static_written = true;
            let mount = StampedPose {
                stamp_s,
                parent: BASE_FRAME.into(),
                child: self.topics.laser_frame.clone(),
                x_m: self.mount.x_m,
                y_m: self.mount.y_m,
                yaw_rad: self.mount.theta_rad,
                flipped: false,
            };
            let tf = encode_tf_message(&[mount]);
            let id = self.tf_static;
            self.write(id, stamp_s, &tf)?;
        }
        let t_ns = (stamp_s * 1e9).round() as u64;
        self.sequence += 1;
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: t_ns,
            publish_time: t_ns,
        };
        self.mcap
            .write_to_known_channel(&header, data)
            .map_err(bag_error)
    }

    /// Writes a scan on the scan topic (its `frame_id` should be the laser frame), logged at
    /// its stamp; `scan_time_s` is the time between scans.
    ///
    /// Errors: a stamp that is negative or not finite; writing fails.
    pub fn write_scan(&mut self, scan: &LaserScanMsg, scan_time_s: f32) -> Result<()> {
        let data = encode_laser_scan(scan, scan_time_s);
        self.write(self.scan, scan.stamp_s, &data)
    }

    /// Writes the odometry pose of `base_link` in `odom` at `t_s`, with forward speed `v_mps`
    /// and turn rate `w_rad_s`.
    ///
    /// Errors: as [`BagWriter::write_scan`].
    pub fn write_odometry(
        &mut self,
        t_s: f64,
        pose: Pose2,
        v_mps: f64,
        w_rad_s: f64,
    ) -> Result<()> {
        self.write_odometry_with_covariance(t_s, pose, v_mps, w_rad_s, &PlanarCovariance::default())
    }

    /// [`BagWriter::write_odometry`] with the pose's and the twist's covariances.
    ///
    /// Errors: as [`BagWriter::write_scan`].
    pub fn write_odometry_with_covariance(
        &mut self,
        t_s: f64,
        pose: Pose2,
        v_mps: f64,
        w_rad_s: f64,
        cov: &PlanarCovariance,
    ) -> Result<()> {
        let p = stamped(t_s, ODOM_FRAME, BASE_FRAME, pose);
        let data = encode_odometry_with_covariance(&p, v_mps, w_rad_s, cov);
        self.write(self.odometry, t_s, &data)
    }

    /// Writes the true pose of `base_link` in [`MAP_FRAME`] at `t_s` on the ground-truth
    /// topic.
    ///
    /// Errors: as [`BagWriter::write_scan`].
    pub fn write_ground_truth(&mut self, t_s: f64, pose: Pose2) -> Result<()> {
        let topic = self.topics.ground_truth.clone();
        self.write_pose(&topic, t_s, MAP_FRAME, pose)
    }

    /// Writes a `geometry_msgs/msg/PoseStamped` on `topic` (its channel added with the first
    /// one): `pose` in `frame` at `t_s`. For other tracked things, such as a person's true
    /// position.
    ///
    /// Errors: as [`BagWriter::write_scan`].
    pub fn write_pose(&mut self, topic: &str, t_s: f64, frame: &str, pose: Pose2) -> Result<()> {
        let id = match self.poses.get(topic) {
            Some(&id) => id,
            None => {
                let id = add_channel(&mut self.mcap, topic, POSE_STAMPED_TYPE, false)?;
                self.poses.insert(topic.to_owned(), id);
                id
            }
        };
        let data = encode_pose_stamped(&stamped(t_s, frame, BASE_FRAME, pose));
        self.write(id, t_s, &data)
    }

    /// Writes one transform on `/tf` (`tf2_msgs/msg/TFMessage`, its channel added with the
    /// first one): the pose of `child` in `parent` at `t_s`. For robots whose poses are only
    /// on TF (`grovemap map --tf-odometry PARENT,CHILD` reads them back).
    ///
    /// Errors: as [`BagWriter::write_scan`].
    pub fn write_transform(
        &mut self,
        t_s: f64,
        parent: &str,
        child: &str,
        pose: Pose2,
    ) -> Result<()> {
        let id = match self.tf {
            Some(id) => id,
            None => {
                let id = add_channel(&mut self.mcap, "/tf", TF_TYPE, false)?;
                self.tf = Some(id);
                id
            }
        };
        let data = encode_tf_message(&[stamped(t_s, parent, child, pose)]);
        self.write(id, t_s, &data)
    }

    /// Writes the summary and footer and returns the destination.
    ///
    /// Errors: writing fails.
    pub fn finish(mut self) -> Result<W> {
        self.mcap.finish().map_err(bag_error)?;
        Ok(self.mcap.into_inner())
    }
}

/// Adds the CDR channel `topic` of message type `ty`, with its `ros2msg` schema and rosbag2's
/// QoS metadata: reliable, and transient-local (latched) when `latched` (`/tf_static`).
fn add_channel<W: Write + Seek>(
    mcap: &mut mcap::Writer<W>,
    topic: &str,
    ty: &str,
    latched: bool,
) -> Result<u16> {
    let text = schema_text(ty).unwrap_or_default();
    let schema = mcap
        .add_schema(ty, "ros2msg", text.as_bytes())
        .map_err(bag_error)?;
    let durability = if latched { 1 } else { 2 };
    let qos = format!(
        "- history: 3\n  depth: 0\n  reliability: 1\n  durability: {durability}\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false\n"
    );
    let metadata = BTreeMap::from([("offered_qos_profiles".to_owned(), qos)]);
    mcap.add_channel(schema, topic, "cdr", &metadata)
        .map_err(bag_error)
}

fn stamped(t_s: f64, parent: &str, child: &str, pose: Pose2) -> StampedPose {
    StampedPose {
        stamp_s: t_s,
        parent: parent.into(),
        child: child.into(),
        x_m: pose.x_m,
        y_m: pose.y_m,
        yaw_rad: pose.theta_rad,
        flipped: false,
    }
}
