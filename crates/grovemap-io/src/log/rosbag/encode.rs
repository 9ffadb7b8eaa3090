//! Little-endian CDR encoders of the messages a bag written by [`super::BagWriter`] holds, the
//! inverses of the decoders in [`super::cdr`], and the `ros2msg` schema texts that name their
//! layouts for other readers (`ros2 bag`, Foxglove, `rosbags`).
//!
//! The layout rules are the decoders': a 4-byte encapsulation header `00 01 00 00` (CDR,
//! little-endian), then each primitive aligned to its size (at most 8) relative to the byte
//! after the header; a string is a `u32` length counting its NUL, then the bytes and the NUL;
//! a sequence a `u32` count, then the elements.

use super::cdr::{LaserScanMsg, StampedPose};

/// A little-endian CDR message under construction.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    /// An empty message: only the encapsulation header (CDR, little-endian).
    pub fn new() -> Self {
        Self {
            buf: vec![0, 1, 0, 0],
        }
    }

    /// Pads with zeros to a multiple of `align` bytes after the header.
    fn align(&mut self, align: usize) {
        while !(self.buf.len() - 4).is_multiple_of(align) {
            self.buf.push(0);
        }
    }

    /// A `uint32`.
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.align(4);
        self.buf.extend(v.to_le_bytes());
        self
    }

    /// An `int32`.
    pub fn i32(&mut self, v: i32) -> &mut Self {
        self.align(4);
        self.buf.extend(v.to_le_bytes());
        self
    }

    /// A `float32`.
    pub fn f32(&mut self, v: f32) -> &mut Self {
        self.u32(v.to_bits())
    }

    /// A `float64`.
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.align(8);
        self.buf.extend(v.to_le_bytes());
        self
    }

    /// A `string` (`s` must not contain NUL; the frame ids written here never do).
    pub fn string(&mut self, s: &str) -> &mut Self {
        self.u32(s.len() as u32 + 1);
        self.buf.extend(s.as_bytes());
        self.buf.push(0);
        self
    }

    /// A `float32[]` sequence.
    pub fn f32_seq(&mut self, v: &[f32]) -> &mut Self {
        self.u32(v.len() as u32);
        for x in v {
            self.buf.extend(x.to_le_bytes());
        }
        self
    }

    /// A `std_msgs/Header`: the stamp (seconds, split into whole seconds and nanoseconds,
    /// floored) and the frame id.
    pub fn header(&mut self, stamp_s: f64, frame_id: &str) -> &mut Self {
        let (sec, nanosec) = split_stamp(stamp_s);
        self.i32(sec).u32(nanosec).string(frame_id)
    }

    /// A planar pose as `geometry_msgs/Point` (z = 0) and `Quaternion` (a rotation about z).
    fn planar_pose(&mut self, x_m: f64, y_m: f64, yaw_rad: f64) -> &mut Self {
        let (s, c) = (0.5 * yaw_rad).sin_cos();
        self.f64(x_m).f64(y_m).f64(0.0);
        self.f64(0.0).f64(0.0).f64(s).f64(c)
    }

    /// A planar pose upside down: `Rz(yaw) Rx(pi)`, the quaternion `(cos(yaw/2), sin(yaw/2),
    /// 0, 0)`.
    fn flipped_pose(&mut self, x_m: f64, y_m: f64, yaw_rad: f64) -> &mut Self {
        let (s, c) = (0.5 * yaw_rad).sin_cos();
        self.f64(x_m).f64(y_m).f64(0.0);
        self.f64(c).f64(s).f64(0.0).f64(0.0)
    }

    /// The finished message.
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
}

/// A stamp in seconds as ROS's `(sec, nanosec)`: `sec = floor(t)`, `nanosec` the rest rounded
/// to the nanosecond (carried into `sec` at 10^9). Stamps outside `i32` seconds saturate.
pub fn split_stamp(stamp_s: f64) -> (i32, u32) {
    let ns = (stamp_s * 1e9).round();
    let sec = (ns / 1e9).floor();
    let nanosec = (ns - sec * 1e9).clamp(0.0, 999_999_999.0);
    (
        sec.clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32,
        nanosec as u32,
    )
}

/// Encodes a `sensor_msgs/msg/LaserScan` with `time_increment` 0, the given `scan_time_s`
/// and no intensities.
///
/// ```
/// use grovemap_io::rosbag::{LaserScanMsg, decode_laser_scan, encode_laser_scan};
/// let scan = LaserScanMsg {
///     stamp_s: 12.25,
///     frame_id: "laser".into(),
///     angle_min_rad: -1.5,
///     angle_max_rad: 1.5,
///     angle_increment_rad: 1.5,
///     range_min_m: 0.05,
///     range_max_m: 30.0,
///     ranges_m: vec![1.0, f32::INFINITY, 2.5],
/// };
/// assert_eq!(decode_laser_scan(&encode_laser_scan(&scan, 0.1))?, scan);
/// # Ok::<(), grovemap_io::rosbag::CdrError>(())
/// ```
pub fn encode_laser_scan(scan: &LaserScanMsg, scan_time_s: f32) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.header(scan.stamp_s, &scan.frame_id)
        .f32(scan.angle_min_rad)
        .f32(scan.angle_max_rad)
        .f32(scan.angle_increment_rad)
        .f32(0.0)
        .f32(scan_time_s)
        .f32(scan.range_min_m)
        .f32(scan.range_max_m)
        .f32_seq(&scan.ranges_m)
        .f32_seq(&[]);
    w.into_bytes()
}

/// Encodes a `nav_msgs/msg/Odometry` with the pose of `p` (`parent -> child`), zero
/// covariances and the twist `(v_mps, 0, 0)`, `(0, 0, w_rad_s)` in the child frame.
pub fn encode_odometry(p: &StampedPose, v_mps: f64, w_rad_s: f64) -> Vec<u8> {
    encode_odometry_with_covariance(p, v_mps, w_rad_s, &PlanarCovariance::default())
}

/// The covariances of a planar odometry: the pose's `(x, y, yaw)` and the twist's
/// `(v, w)` (forward speed, turn rate), as [`encode_odometry_with_covariance`] writes them
/// into the message's 6 x 6 matrices (rows and columns `x, y, z, roll, pitch, yaw`; the
/// twist's `v` on `x`, `w` on `yaw`). The other entries are 0: a planar base moves in the
/// plane exactly.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlanarCovariance {
    /// Covariance of the pose's `(x, y, yaw)`: m^2, m rad, rad^2.
    pub pose: [[f64; 3]; 3],
    /// Covariance of the twist's `(v, w)`: (m/s)^2, m rad / s^2, (rad/s)^2.
    pub twist: [[f64; 2]; 2],
}

/// The row-major 6 x 6 matrix holding `m` at rows and columns `axes`, zero elsewhere.
fn embed<const N: usize>(axes: [usize; N], m: &[[f64; N]; N]) -> [f64; 36] {
    let mut out = [0.0; 36];
    for (a, &i) in axes.iter().enumerate() {
        for (b, &j) in axes.iter().enumerate() {
            out[6 * i + j] = m[a][b];
        }
    }
    out
}

/// [`encode_odometry`] with the covariances of `cov`.
pub fn encode_odometry_with_covariance(
    p: &StampedPose,
    v_mps: f64,
    w_rad_s: f64,
    cov: &PlanarCovariance,
) -> Vec<u8> {
    // The 6 x 6 index of each planar axis: x 0, y 1, yaw 5.
    let pose = embed([0, 1, 5], &cov.pose);
    let twist = embed([0, 5], &cov.twist);
    let mut w = CdrWriter::new();
    w.header(p.stamp_s, &p.parent)
        .string(&p.child)
        .planar_pose(p.x_m, p.y_m, p.yaw_rad);
    for v in pose {
        w.f64(v);
    }
    w.f64(v_mps)
        .f64(0.0)
        .f64(0.0)
        .f64(0.0)
        .f64(0.0)
        .f64(w_rad_s);
    for v in twist {
        w.f64(v);
    }
    w.into_bytes()
}

/// Encodes a `tf2_msgs/msg/TFMessage` of planar transforms (`parent -> child` each).
pub fn encode_tf_message(transforms: &[StampedPose]) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.u32(transforms.len() as u32);
    for t in transforms {
        w.header(t.stamp_s, &t.parent).string(&t.child);
        if t.flipped {
            w.flipped_pose(t.x_m, t.y_m, t.yaw_rad);
        } else {
            w.planar_pose(t.x_m, t.y_m, t.yaw_rad);
        }
    }
    w.into_bytes()
}

/// Encodes a `geometry_msgs/msg/PoseStamped`: the pose of `p.child` in `p.parent` (the
/// message has no child frame: the topic says whose pose it is).
pub fn encode_pose_stamped(p: &StampedPose) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.header(p.stamp_s, &p.parent)
        .planar_pose(p.x_m, p.y_m, p.yaw_rad);
    w.into_bytes()
}

/// The schema name of ground-truth poses.
pub const POSE_STAMPED_TYPE: &str = "geometry_msgs/msg/PoseStamped";

/// The separator line `ros2 bag record` puts before each nested definition.
const SEP: &str =
    "================================================================================\n";

const HEADER_DEF: &str = "MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
";
const TIME_DEF: &str = "MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
";
const POSE_DEF: &str = "MSG: geometry_msgs/Pose
Point position
Quaternion orientation
";
const POINT_DEF: &str = "MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
";
const QUATERNION_DEF: &str = "MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
";
const VECTOR3_DEF: &str = "MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
";

/// A top-level definition followed by its nested ones, each after [`SEP`].
fn with_nested(top: &str, nested: &[&str]) -> String {
    let mut s = top.to_owned();
    for n in nested {
        s.push_str(SEP);
        s.push_str(n);
    }
    s
}

/// The `ros2msg` schema text of a message type written by [`super::BagWriter`]: its
/// definition, then those of the types it uses, each after a line of `=` and `MSG: type`
/// (the concatenation `ros2 bag record` stores).
pub fn schema_text(type_name: &str) -> Option<String> {
    let text = match type_name {
        super::LASER_SCAN_TYPE => with_nested(
            "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\nfloat32 time_increment\nfloat32 scan_time\nfloat32 range_min\nfloat32 range_max\nfloat32[] ranges\nfloat32[] intensities\n",
            &[HEADER_DEF, TIME_DEF],
        ),
        super::ODOMETRY_TYPE => with_nested(
            "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
            &[
                HEADER_DEF,
                TIME_DEF,
                "MSG: geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance\n",
                POSE_DEF,
                POINT_DEF,
                QUATERNION_DEF,
                "MSG: geometry_msgs/TwistWithCovariance\nTwist twist\nfloat64[36] covariance\n",
                "MSG: geometry_msgs/Twist\nVector3 linear\nVector3 angular\n",
                VECTOR3_DEF,
            ],
        ),
        super::TF_TYPE => with_nested(
            "geometry_msgs/TransformStamped[] transforms\n",
            &[
                "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\nTransform transform\n",
                HEADER_DEF,
                TIME_DEF,
                "MSG: geometry_msgs/Transform\nVector3 translation\nQuaternion rotation\n",
                VECTOR3_DEF,
                QUATERNION_DEF,
            ],
        ),
        POSE_STAMPED_TYPE => with_nested(
            "std_msgs/Header header\nPose pose\n",
            &[HEADER_DEF, TIME_DEF, POSE_DEF, POINT_DEF, QUATERNION_DEF],
        ),
        _ => return None,
    };
    Some(text)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::super::cdr::{decode_odometry, decode_tf_message};
    use super::*;

    fn pose(t: f64, parent: &str, child: &str, x: f64, y: f64, yaw: f64) -> StampedPose {
        StampedPose {
            stamp_s: t,
            parent: parent.into(),
            child: child.into(),
            x_m: x,
            y_m: y,
            yaw_rad: yaw,
            flipped: false,
        }
    }

    #[test]
    fn planar_covariances_land_on_the_x_y_and_yaw_rows_and_columns() {
        use super::super::cdr::CdrReader;
        let cov = PlanarCovariance {
            pose: [[1.0, 2.0, 3.0], [2.0, 4.0, 5.0], [3.0, 5.0, 6.0]],
            twist: [[7.0, 8.0], [8.0, 9.0]],
        };
        let p = pose(1.0, "odom", "base_link", 1.0, 2.0, 0.5);
        let bytes = encode_odometry_with_covariance(&p, 0.5, 0.1, &cov);
        // The pose decodes as ever; then read the two matrices where the reader skips them.
        assert_eq!(decode_odometry(&bytes).unwrap(), p);
        let mut r = CdrReader::new(&bytes).unwrap();
        r.header().unwrap();
        r.string("child").unwrap();
        for _ in 0..7 {
            r.f64("pose").unwrap();
        }
        let read36 = |r: &mut CdrReader<'_>| -> Vec<f64> {
            (0..36).map(|_| r.f64("covariance").unwrap()).collect()
        };
        let pose_cov = read36(&mut r);
        for _ in 0..6 {
            r.f64("twist").unwrap();
        }
        let twist_cov = read36(&mut r);
        r.finish().unwrap();
        let axes = [0usize, 1, 5];
        for (a, &i) in axes.iter().enumerate() {
            for (b, &j) in axes.iter().enumerate() {
                assert_eq!(pose_cov[6 * i + j], cov.pose[a][b]);
            }
        }
        assert_eq!(pose_cov.iter().filter(|v| **v != 0.0).count(), 9);
        assert_eq!(
            [twist_cov[0], twist_cov[5], twist_cov[30], twist_cov[35]],
            [7.0, 8.0, 8.0, 9.0]
        );
        assert_eq!(twist_cov.iter().filter(|v| **v != 0.0).count(), 4);
    }

    #[test]
    fn stamps_split_into_seconds_and_nanoseconds() {
        assert_eq!(split_stamp(12.25), (12, 250_000_000));
        assert_eq!(split_stamp(0.0), (0, 0));
        assert_eq!(split_stamp(1.999_999_999_9), (2, 0));
        assert_eq!(split_stamp(-0.5), (-1, 500_000_000));
        assert_eq!(split_stamp(1e12).0, i32::MAX);
    }

    #[test]
    fn odometry_tf_and_poses_decode_to_what_was_encoded() {
        for (i, frame) in ["odom", "o", "map_frame"].into_iter().enumerate() {
            let yaw = -3.0 + i as f64 * 2.9;
            let p = pose(3.1 + i as f64, frame, "base_link", 1.5, -2.25, yaw);
            let back = decode_odometry(&encode_odometry(&p, 0.5, 0.1)).unwrap();
            assert_eq!(
                (back.parent.as_str(), back.child.as_str()),
                (frame, "base_link")
            );
            assert!((back.stamp_s - p.stamp_s).abs() < 1e-9);
            assert_eq!((back.x_m, back.y_m), (p.x_m, p.y_m));
            assert!((back.yaw_rad - yaw).abs() < 1e-12);
            let tf = [p.clone(), pose(0.0, "base_link", "laser", 0.16, 0.0, 0.0)];
            let back = decode_tf_message(&encode_tf_message(&tf)).unwrap();
            assert_eq!(back.len(), 2);
            assert_eq!(back[1].child, "laser");
            assert!((back[0].yaw_rad - yaw).abs() < 1e-12);
        }
        assert!(
            decode_tf_message(&encode_tf_message(&[]))
                .unwrap()
                .is_empty()
        );
    }

    #[test]
    fn every_schema_names_its_nested_types() {
        for t in [
            super::super::LASER_SCAN_TYPE,
            super::super::ODOMETRY_TYPE,
            super::super::TF_TYPE,
            POSE_STAMPED_TYPE,
        ] {
            let text = schema_text(t).unwrap();
            assert!(text.contains("MSG: std_msgs/Header"), "{t}");
            assert!(text.contains("MSG: builtin_interfaces/Time"), "{t}");
        }
        assert!(schema_text("std_msgs/msg/String").is_none());
    }
}
