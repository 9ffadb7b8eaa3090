//! Hand-written, bounds-checked decoders of the few ROS 2 CDR messages a map needs:
//! `sensor_msgs/msg/LaserScan`, `nav_msgs/msg/Odometry` (up to its pose) and
//! `tf2_msgs/msg/TFMessage`.
//!
//! A serialized message starts with a 4-byte encapsulation header: a 2-byte big-endian
//! representation id (`0x0000` CDR big-endian, `0x0001` CDR little-endian; anything else is
//! rejected) and 2 option bytes. Primitives are aligned to their size (at most 8) relative to
//! the byte **after** the header; strings are a `u32` length (including the NUL) then the
//! bytes; sequences are a `u32` count then the elements. Every read checks the bounds, so a
//! truncated or mis-typed message is a [`CdrError`], never a panic.

/// Why a CDR message could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum CdrError {
    /// The message is shorter than the 4-byte encapsulation header.
    #[error("{len} bytes is shorter than the 4-byte CDR encapsulation header")]
    NoHeader {
        /// The message's length in bytes.
        len: usize,
    },
    /// The representation id is not plain CDR.
    #[error(
        "representation id {id:#06x} is not plain CDR (expected 0x0000 big-endian or 0x0001 little-endian){}",
        if *id == 0x28b5 { "; 28 b5 is the zstd magic: the bag's messages are compressed (rosbag2's message compression); convert the bag uncompressed with `ros2 bag convert` first" } else { "" }
    )]
    NotCdr {
        /// The 2-byte representation id.
        id: u16,
    },
    /// The message ends inside a field.
    #[error("truncated: {field} needs {needed} bytes at offset {offset}, the message has {len}")]
    Truncated {
        /// The field being read.
        field: &'static str,
        /// Bytes the field needs.
        needed: usize,
        /// Offset of the field after the header.
        offset: usize,
        /// Bytes after the header.
        len: usize,
    },
    /// A string is not NUL-terminated UTF-8 (or its length is 0).
    #[error("{field} is not a NUL-terminated UTF-8 string")]
    BadString {
        /// The field being read.
        field: &'static str,
    },
    /// Bytes are left over after the last field: the message is of another type.
    #[error("{extra} bytes left after the last field (a message of another type?)")]
    TrailingBytes {
        /// Bytes left, beyond the 3 a writer may pad with.
        extra: usize,
    },
}

/// A cursor over one CDR message body (after the header).
#[derive(Debug)]
pub struct CdrReader<'a> {
    body: &'a [u8],
    pos: usize,
    little_endian: bool,
}

impl<'a> CdrReader<'a> {
    /// Reads the encapsulation header of `message` and returns a cursor on its body.
    ///
    /// Errors: shorter than 4 bytes; a representation id other than `0x0000`/`0x0001`.
    pub fn new(message: &'a [u8]) -> Result<Self, CdrError> {
        let (Some(&hi), Some(&lo), Some(body)) =
            (message.first(), message.get(1), message.get(4..))
        else {
            return Err(CdrError::NoHeader { len: message.len() });
        };
        let id = u16::from_be_bytes([hi, lo]);
        let little_endian = match id {
            0x0000 => false,
            0x0001 => true,
            _ => return Err(CdrError::NotCdr { id }),
        };
        Ok(Self {
            body,
            pos: 0,
            little_endian,
        })
    }

    /// Whether the body is little-endian.
    pub fn little_endian(&self) -> bool {
        self.little_endian
    }

    /// Bytes not yet read.
    pub fn remaining(&self) -> usize {
        self.body.len().saturating_sub(self.pos)
    }

    /// Takes `n` bytes after aligning to `align`.
    fn take(&mut self, align: usize, n: usize, field: &'static str) -> Result<&'a [u8], CdrError> {
        let start = self.pos.next_multiple_of(align);
        let bytes = start
            .checked_add(n)
            .and_then(|end| self.body.get(start..end))
            .ok_or(CdrError::Truncated {
                field,
                needed: n,
                offset: start,
                len: self.body.len(),
            })?;
        self.pos = start + n;
        Ok(bytes)
    }

    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], CdrError> {
        let b = self.take(N, N, field)?;
        let mut a = [0u8; N];
        a.copy_from_slice(b);
        Ok(a)
    }

    /// A `uint32`.
    pub fn u32(&mut self, field: &'static str) -> Result<u32, CdrError> {
        let a = self.array::<4>(field)?;
        Ok(if self.little_endian {
            u32::from_le_bytes(a)
        } else {
            u32::from_be_bytes(a)
        })
    }

    /// An `int32`.
    pub fn i32(&mut self, field: &'static str) -> Result<i32, CdrError> {
        let a = self.array::<4>(field)?;
        Ok(if self.little_endian {
            i32::from_le_bytes(a)
        } else {
            i32::from_be_bytes(a)
        })
    }

    /// A `float32`.
    pub fn f32(&mut self, field: &'static str) -> Result<f32, CdrError> {
        Ok(f32::from_bits(self.u32(field)?))
    }

    /// A `float64`.
    pub fn f64(&mut self, field: &'static str) -> Result<f64, CdrError> {
        let a = self.array::<8>(field)?;
        Ok(f64::from_bits(if self.little_endian {
            u64::from_le_bytes(a)
        } else {
            u64::from_be_bytes(a)
        }))
    }

    /// A `string`: `u32` length including the NUL, then the bytes.
    pub fn string(&mut self, field: &'static str) -> Result<&'a str, CdrError> {
        let n = self.u32(field)? as usize;
        let bytes = self.take(1, n, field)?;
        match bytes.split_last() {
            Some((0, text)) => std::str::from_utf8(text).map_err(|_| CdrError::BadString { field }),
            _ => Err(CdrError::BadString { field }),
        }
    }

    /// A sequence length, checked against the bytes left (`elem_size` bytes each), so a
    /// corrupt count cannot make the caller allocate gigabytes.
    pub fn seq_len(&mut self, elem_size: usize, field: &'static str) -> Result<usize, CdrError> {
        let n = self.u32(field)? as usize;
        let needed = n.saturating_mul(elem_size.max(1));
        if needed > self.remaining() {
            return Err(CdrError::Truncated {
                field,
                needed,
                offset: self.pos,
                len: self.body.len(),
            });
        }
        Ok(n)
    }

    /// A `float32[]` sequence.
    pub fn f32_seq(&mut self, field: &'static str) -> Result<Vec<f32>, CdrError> {
        let n = self.seq_len(4, field)?;
        // One bounds check for the whole sequence, then a plain loop over its bytes.
        let bytes = self.take(4, n * 4, field)?;
        let from: fn([u8; 4]) -> f32 = if self.little_endian {
            f32::from_le_bytes
        } else {
            f32::from_be_bytes
        };
        Ok(bytes
            .chunks_exact(4)
            .map(|c| from([c[0], c[1], c[2], c[3]]))
            .collect())
    }

    /// Skips `n` bytes aligned to `align` (fields the caller does not need).
    pub fn skip(&mut self, align: usize, n: usize, field: &'static str) -> Result<(), CdrError> {
        self.take(align, n, field).map(|_| ())
    }

    /// Checks that at most 3 padding bytes are left.
    pub fn finish(&self) -> Result<(), CdrError> {
        match self.remaining() {
            0..=3 => Ok(()),
            extra => Err(CdrError::TrailingBytes { extra }),
        }
    }

    /// A `std_msgs/Header`: the stamp in seconds and the frame id.
    pub fn header(&mut self) -> Result<(f64, &'a str), CdrError> {
        let sec = self.i32("header.stamp.sec")?;
        let nanosec = self.u32("header.stamp.nanosec")?;
        let frame = self.string("header.frame_id")?;
        Ok((f64::from(sec) + f64::from(nanosec) * 1e-9, frame))
    }

    /// A `geometry_msgs/Quaternion` as its yaw (the direction of the rotated x axis),
    /// radians, and whether it turns the z axis down.
    fn yaw(&mut self, field: &'static str) -> Result<(f64, bool), CdrError> {
        let x = self.f64(field)?;
        let y = self.f64(field)?;
        let z = self.f64(field)?;
        let w = self.f64(field)?;
        Ok((
            yaw_of_quaternion(x, y, z, w),
            1.0 - 2.0 * (x * x + y * y) < 0.0,
        ))
    }

    /// Three `float64` (a `Point` or `Vector3`), returning `x, y`.
    fn xy(&mut self, field: &'static str) -> Result<(f64, f64), CdrError> {
        let x = self.f64(field)?;
        let y = self.f64(field)?;
        self.f64(field)?;
        Ok((x, y))
    }
}

/// The yaw of a unit quaternion `(x, y, z, w)`: `atan2(2(wz + xy), 1 - 2(y^2 + z^2))`.
pub fn yaw_of_quaternion(x: f64, y: f64, z: f64, w: f64) -> f64 {
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// A decoded `sensor_msgs/msg/LaserScan` (intensities dropped).
#[derive(Debug, Clone, PartialEq)]
pub struct LaserScanMsg {
    /// `header.stamp`, seconds.
    pub stamp_s: f64,
    /// `header.frame_id`.
    pub frame_id: String,
    /// Direction of the first beam, radians.
    pub angle_min_rad: f32,
    /// Direction of the last beam, radians.
    pub angle_max_rad: f32,
    /// Step between beams, radians.
    pub angle_increment_rad: f32,
    /// Minimum valid range, metres.
    pub range_min_m: f32,
    /// Maximum range, metres.
    pub range_max_m: f32,
    /// The ranges, metres.
    pub ranges_m: Vec<f32>,
}

/// Decodes a serialized `sensor_msgs/msg/LaserScan`.
///
/// Layout after the header: `int32 sec, uint32 nanosec, string frame_id, float32 angle_min,
/// angle_max, angle_increment, time_increment, scan_time, range_min, range_max, float32[]
/// ranges, float32[] intensities`.
///
/// Errors: see [`CdrError`].
///
/// ```
/// use grovemap_io::rosbag::decode_laser_scan;
/// let mut m = vec![0, 1, 0, 0];                         // CDR little-endian
/// m.extend(7i32.to_le_bytes());                         // stamp.sec
/// m.extend(0u32.to_le_bytes());                         // stamp.nanosec
/// m.extend(2u32.to_le_bytes()); m.extend(b"l\0\0\0");   // frame_id "l", 2 pad bytes
/// for v in [-1.0f32, 1.0, 1.0, 0.0, 0.1, 0.1, 30.0] { m.extend(v.to_le_bytes()); }
/// m.extend(3u32.to_le_bytes());
/// for r in [1.0f32, f32::NAN, 2.0] { m.extend(r.to_le_bytes()); }
/// m.extend(0u32.to_le_bytes());                         // no intensities
/// let scan = decode_laser_scan(&m)?;
/// assert_eq!((scan.stamp_s, scan.frame_id.as_str(), scan.ranges_m.len()), (7.0, "l", 3));
/// assert!(decode_laser_scan(&m[..m.len() - 5]).is_err());
/// # Ok::<(), grovemap_io::rosbag::CdrError>(())
/// ```
pub fn decode_laser_scan(message: &[u8]) -> Result<LaserScanMsg, CdrError> {
    let mut r = CdrReader::new(message)?;
    let (stamp_s, frame) = r.header()?;
    let frame_id = frame.to_owned();
    let angle_min_rad = r.f32("angle_min")?;
    let angle_max_rad = r.f32("angle_max")?;
    let angle_increment_rad = r.f32("angle_increment")?;
    r.f32("time_increment")?;
    r.f32("scan_time")?;
    let range_min_m = r.f32("range_min")?;
    let range_max_m = r.f32("range_max")?;
    let ranges_m = r.f32_seq("ranges")?;
    let n = r.seq_len(4, "intensities")?;
    r.skip(4, n * 4, "intensities")?;
    r.finish()?;
    Ok(LaserScanMsg {
        stamp_s,
        frame_id,
        angle_min_rad,
        angle_max_rad,
        angle_increment_rad,
        range_min_m,
        range_max_m,
        ranges_m,
    })
}

/// A planar transform or pose between two frames at a time (from odometry or TF).
#[derive(Debug, Clone, PartialEq)]
pub struct StampedPose {
    /// The stamp, seconds.
    pub stamp_s: f64,
    /// The parent frame (`header.frame_id`, e.g. `odom`).
    pub parent: String,
    /// The child frame (`child_frame_id`, e.g. `base_link`).
    pub child: String,
    /// The child's x in the parent, metres.
    pub x_m: f64,
    /// The child's y in the parent, metres.
    pub y_m: f64,
    /// The child's heading (yaw) in the parent, radians: the direction of its x axis.
    pub yaw_rad: f64,
    /// Whether the child is upside down in the parent: its z axis points down
    /// (`1 - 2 (qx^2 + qy^2) < 0`, a rotation of about pi about a horizontal axis). The
    /// child's planar angles are then mirrored in the parent: a scanner mounted upside down
    /// sweeps clockwise seen from above.
    pub flipped: bool,
}

/// Decodes the pose of a serialized `nav_msgs/msg/Odometry` (the twist is not read).
///
/// Layout: `Header header, string child_frame_id, Pose pose (Point 3 x float64, Quaternion
/// 4 x float64), float64[36] covariance, TwistWithCovariance twist`.
///
/// Errors: see [`CdrError`].
pub fn decode_odometry(message: &[u8]) -> Result<StampedPose, CdrError> {
    let mut r = CdrReader::new(message)?;
    let (stamp_s, parent) = r.header()?;
    let child = r.string("child_frame_id")?;
    let (x_m, y_m) = r.xy("pose.position")?;
    let (yaw_rad, flipped) = r.yaw("pose.orientation")?;
    r.skip(8, 36 * 8, "pose.covariance")?;
    r.skip(8, 6 * 8, "twist.twist")?;
    r.skip(8, 36 * 8, "twist.covariance")?;
    r.finish()?;
    Ok(StampedPose {
        stamp_s,
        parent: parent.to_owned(),
        child: child.to_owned(),
        x_m,
        y_m,
        yaw_rad,
        flipped,
    })
}

/// Decodes a serialized `tf2_msgs/msg/TFMessage`: a sequence of
/// `geometry_msgs/TransformStamped` (`Header, string child_frame_id, Vector3 translation,
/// Quaternion rotation`).
///
/// Errors: see [`CdrError`].
pub fn decode_tf_message(message: &[u8]) -> Result<Vec<StampedPose>, CdrError> {
    let mut r = CdrReader::new(message)?;
    // Each transform is at least 4 + 4 + 4 + 4 + 7 * 8 bytes.
    let n = r.seq_len(72, "transforms")?;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let (stamp_s, parent) = r.header()?;
        let child = r.string("child_frame_id")?;
        let (x_m, y_m) = r.xy("transform.translation")?;
        let (yaw_rad, flipped) = r.yaw("transform.rotation")?;
        out.push(StampedPose {
            stamp_s,
            parent: parent.to_owned(),
            child: child.to_owned(),
            x_m,
            y_m,
            yaw_rad,
            flipped,
        });
    }
    r.finish()?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;

    /// A LaserScan serialized by hand, in either byte order.
    fn scan_bytes(little: bool, frame: &str, ranges: &[f32]) -> Vec<u8> {
        let u32b = |v: u32| {
            if little {
                v.to_le_bytes()
            } else {
                v.to_be_bytes()
            }
        };
        let mut m = vec![0, u8::from(little), 0, 0];
        m.extend(u32b(12));
        m.extend(u32b(500_000_000));
        m.extend(u32b(frame.len() as u32 + 1));
        m.extend(frame.as_bytes());
        m.push(0);
        while !(m.len() - 4).is_multiple_of(4) {
            m.push(0);
        }
        for v in [-0.5f32, 0.5, 0.25, 0.0, 0.1, 0.05, 30.0] {
            m.extend(u32b(v.to_bits()));
        }
        m.extend(u32b(ranges.len() as u32));
        for r in ranges {
            m.extend(u32b(r.to_bits()));
        }
        m.extend(u32b(0));
        m
    }

    #[test]
    fn both_byte_orders_decode_the_same() {
        let ranges = [1.0, f32::NAN, f32::INFINITY, 0.0, 2.5];
        for frame in ["laser", "l", "base_scan"] {
            let le = decode_laser_scan(&scan_bytes(true, frame, &ranges)).unwrap();
            let be = decode_laser_scan(&scan_bytes(false, frame, &ranges)).unwrap();
            assert_eq!(le.frame_id, frame);
            assert_eq!(le.stamp_s, 12.5);
            assert_eq!(le.angle_increment_rad, 0.25);
            for (a, b) in le.ranges_m.iter().zip(&be.ranges_m) {
                assert_eq!(a.to_bits(), b.to_bits());
            }
            assert_eq!(le.ranges_m.len(), 5);
        }
    }

    #[test]
    fn every_truncation_is_an_error() {
        let m = scan_bytes(true, "laser", &[1.0, 2.0, 3.0]);
        for n in 0..m.len() - 3 {
            assert!(decode_laser_scan(&m[..n]).is_err(), "{n}");
        }
    }

    #[test]
    fn other_representations_are_rejected() {
        let mut m = scan_bytes(true, "laser", &[1.0]);
        m[1] = 0x07;
        assert_eq!(decode_laser_scan(&m), Err(CdrError::NotCdr { id: 7 }));
    }

    #[test]
    fn a_huge_sequence_count_is_truncation_not_allocation() {
        let mut m = scan_bytes(true, "l", &[]);
        let at = m.len() - 8;
        m[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(
            decode_laser_scan(&m),
            Err(CdrError::Truncated {
                field: "ranges",
                ..
            })
        ));
    }

    #[test]
    fn yaw_of_a_rotation_about_z() {
        for yaw in [-3.0f64, -1.0, 0.0, 0.7, 3.1] {
            let (s, c) = (yaw / 2.0).sin_cos();
            assert!((yaw_of_quaternion(0.0, 0.0, s, c) - yaw).abs() < 1e-12);
        }
    }
}
