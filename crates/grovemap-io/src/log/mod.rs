//! Robot logs in: CARMEN text logs, a simple scans-and-poses CSV, and pedestrian trajectory
//! files, all read line by line into one record type, [`LogRecord`].
//!
//! A [`LogReader`] is an iterator of `Result<LogRecord>` over any [`BufRead`]: it holds one
//! line at a time, so a 10 MB log costs a few kilobytes of memory. Each record carries the
//! 1-based number of the line it came from.
//!
//! # Recoverable and unrecoverable problems
//!
//! A log from a real robot has bad lines: a truncated last line (the logger was killed), a
//! field that is not a number, a scan whose range count does not match its header, a pose
//! with NaN, time stamps that go backwards. These are *recoverable*: the line is skipped and
//! counted per [`ProblemKind`] in the reader's [`LogReport`], which also keeps the first
//! [`MAX_REPORTED_PROBLEMS`] as [`LogProblem`]s naming the file, the line and the problem.
//! With [`LogOptions::strict`] the first such problem is an [`Error::Log`] instead. A file that
//! cannot be read is always an error ([`Error::Io`]); after an error the iterator ends.
//!
//! A text log that proves unusable ends with an [`Error::UnusableLog`] after its last record,
//! so that a caller writing an output from it stops before the output: an empty file, no
//! scan or person record at all (odometry alone maps nothing), a CARMEN file in which no line
//! is a CARMEN message, or more than [`UNUSABLE_RATIO`] unreadable lines for every record.
//!
//! Values that cannot be real are malformed lines like a field that is not a number: time
//! stamps beyond [`MAX_TIME_S`], coordinates beyond [`MAX_COORDINATE_M`], headings beyond
//! [`MAX_HEADING_RAD`], a scan whose beams reach beyond a turn either side of ahead or span
//! more than a turn, a non-positive maximum range, a CARMEN `PARAM robot_front_laser_max`
//! that is not a positive number (the line is reported; the maximum range in use stays). A
//! range too large for `f32` (`1e308`) is at or above the maximum range, not infinite.
//!
//! Non-finite ranges (`nan`, `inf`) are *not* skipped scans: they are counted in
//! [`LogReport::non_finite_ranges`] and passed on, so that the scan's other beams are used;
//! [`grovemap::ScanGeometry`] drops them per beam ([`grovemap::DropReason`]), and the store
//! never sees them.
//!
//! # CARMEN (`.log`, `.clf`)
//!
//! One message per line, whitespace separated; `#` starts a comment. Read:
//!
//! - `FLASER n r_1 .. r_n x y theta odom_x odom_y odom_theta ipc_timestamp host logger_timestamp`:
//!   a front laser scan; `x y theta` is the pose of the **laser** in the world (mount =
//!   identity). Beams at `-pi/2 + i * inc` (ROS convention: 0 ahead, counter-clockwise), with
//!   `inc = pi/n` for even `n` (180 beams: 1 deg, 360: 0.5 deg) and `pi/(n-1)` for odd `n`
//!   (181, 361). `RLASER` (rear laser) is read the same way.
//! - `ROBOTLASER1 type start_angle fov resolution max_range accuracy remission_mode n r_1..r_n
//!   m rem_1..rem_m laser_x laser_y laser_theta robot_x robot_y robot_theta tv rv fwd_safety
//!   side_safety turn_axis ipc_timestamp host logger_timestamp`: the scan carries its geometry.
//! - `ODOM x y theta tv rv accel ipc_timestamp host logger_timestamp`: an [`OdomRecord`].
//! - `PARAM name value ...`: counted; `robot_front_laser_max` sets the maximum range of
//!   `FLASER` scans (see [`LogOptions::range_max_m`]).
//!
//! Any other message (`NEFF`, `SYNC`, `TRUEPOS`, `RAWLASER1`, ...) is skipped and counted by
//! name in [`LogReport::other`]. The time stamp is the `ipc_timestamp`. Two quirks of real
//! logs are handled and reported:
//!
//! - **All-zero time stamps** (the Freiburg campus log): a record whose `ipc_timestamp` and
//!   `logger_timestamp` are both exactly 0 gets a substitute: the log's own order with a
//!   nominal period, `t = t_prev + `[`LogOptions::nominal_period_s`] for a scan (the first such
//!   scan gets 0) and the last scan's stamp for an odometry record; counted in
//!   [`LogReport::substituted_stamps`] and [`LogReport::substituted_odometry_stamps`] (the
//!   Intel log has 841 such `ODOM` lines among stamped ones).
//! - **Backward time stamps** (a few in the Intel log): a scan stamped earlier than the
//!   previous scan is skipped ([`ProblemKind::TimeBackwards`]); the store's sampling periods
//!   stay in order.
//!
//! `FLASER` carries no maximum range; readings at or above it are "no return". The default is
//! the `robot_front_laser_max` parameter when the log has one (80.99 m in the Freiburg logs,
//! whose no-return code is 81.83 to 81.91 m), otherwise [`DEFAULT_CARMEN_RANGE_MAX_M`]
//! (49.9 m: the ACES log's no-return code is 50.0 m, Intel's 81.83 m).
//!
//! # Scans CSV (`.csv`)
//!
//! For data recorded elsewhere: one scan per line, comma separated,
//!
//! ```text
//! t,x,y,theta,angle_min,angle_increment,range_max,r0,r1,...,r{n-1}
//! ```
//!
//! `t` in seconds; `x,y,theta` the sensor's world pose (metres, radians; all three may be left
//! empty for a scan without a pose, which then takes the latest pose known to the caller);
//! `angle_min` and `angle_increment` in radians in the ROS convention (0 ahead,
//! counter-clockwise); `range_max` in metres; then the ranges in metres. As in ROS (REP 117),
//! `inf` or a range at or above `range_max` is **no return** (the beam saw free space to its
//! maximum range, which the looks record), while `nan`, `0` or an empty field is an **invalid
//! reading** (no hit and no looks). Blank lines and lines starting with `#` are skipped; a
//! first line whose first field is a name (not a number, with a letter in it) is a header (a
//! byte-order mark before it is ignored), and
//! when it names the range columns (`r0,...`) every row must have that many ranges.
//!
//! # Pedestrian trajectories
//!
//! Each row becomes a [`PersonRecord`]: an [`grovemap::Observation`] at the person's ground
//! position, at the row's time, tagged with the person id modulo 65536.
//!
//! - ETH/UCY `obsmat.txt`: 8 whitespace-separated numbers
//!   `frame id pos_x pos_z pos_y v_x v_z v_y`; position `(pos_x, pos_y)` metres; time
//!   `frame / frame_rate`, where the frame rate is [`LogOptions::frame_rate_hz`] or, by
//!   default, 15 Hz for a file in a folder named `eth_univ` or `seq_eth` and 25 Hz otherwise
//!   (the datasets' README).
//! - Edinburgh Informatics Forum CSV (header `track_id,frame,x_px,y_px,x_m,y_m`): position
//!   `(x_m, -y_m)` (the image's y axis points down; we flip it so that the frame is
//!   counter-clockwise like every other), time `frame / 9` s (the capture runs at about 9
//!   frames per second and varies) unless [`LogOptions::frame_rate_hz`] is set. The file is
//!   sorted by track, so its time goes back at each new track: for pedestrian files this is
//!   counted ([`LogReport::people_time_backwards`]) but the rows are kept.

mod carmen;
mod pedestrians;
pub use pedestrians::PeopleByFrame;
pub mod rosbag;
mod scan_csv;

pub use scan_csv::{write_scan_csv_header, write_scan_csv_line};

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufRead, BufReader, Read as _};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use grovemap::{BearingConvention, Observation, Pose2, ScanGeometry};

use crate::error::{Error, Result};

/// The maximum range of CARMEN `FLASER` scans when the log has no `robot_front_laser_max`
/// parameter and [`LogOptions::range_max_m`] is not set, metres.
pub const DEFAULT_CARMEN_RANGE_MAX_M: f64 = 49.9;

/// A text log with more than this many unreadable lines (malformed, wrong range count,
/// non-finite) for every record it gave is refused at its end ([`Error::UnusableLog`]): over
/// 90 % of its lines are not this format (a CARMEN log read as a scans CSV keeps 3 lines of
/// 8700), or it is too damaged to trust. A damaged but real log (a cut last line, some bad
/// stamps) stays far below.
pub const UNUSABLE_RATIO: u64 = 9;

/// How many problems a [`LogReport`] keeps in full (all are counted).
pub const MAX_REPORTED_PROBLEMS: usize = 16;

/// The longest line a text log may have, bytes (16 MiB: a scans CSV line of a million beams
/// fits). A longer line (a damaged file: a tail of NUL bytes after a power loss has no line
/// end at all) is skipped as malformed without being held in memory.
pub const MAX_LINE_BYTES: usize = 16 << 20;

/// The file formats a [`LogReader`] reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LogFormat {
    /// CARMEN text logs (`FLASER`, `ROBOTLASER1`, `ODOM`, `PARAM`).
    Carmen,
    /// The scans-and-poses CSV (`t,x,y,theta,angle_min,angle_increment,range_max,r0,...`).
    ScanCsv,
    /// Pedestrian trajectories (ETH/UCY `obsmat.txt`, Edinburgh Forum CSV).
    Pedestrians,
    /// ROS 2 bags in MCAP (`.mcap`): CDR `sensor_msgs/msg/LaserScan`, posed from odometry or
    /// TF (see [`rosbag`]).
    Mcap,
    /// ROS 2 bags in the sqlite3 storage (`.db3`, a bag directory or its `metadata.yaml`):
    /// the same messages as [`LogFormat::Mcap`] (see [`rosbag`]). Read from files only
    /// ([`LogReader::open`]); needs the `db3` feature (on by default).
    Db3,
}

impl LogFormat {
    /// The format's name on the command line: `carmen`, `csv`, `pedestrians`, `mcap`, `db3`.
    pub fn name(self) -> &'static str {
        match self {
            LogFormat::Carmen => "carmen",
            LogFormat::ScanCsv => "csv",
            LogFormat::Pedestrians => "pedestrians",
            LogFormat::Mcap => "mcap",
            LogFormat::Db3 => "db3",
        }
    }

    /// What a file of the format is, for messages: "a CARMEN log", "a scans CSV",
    /// "a pedestrian trajectory file", "a ROS 2 bag (MCAP)", "a ROS 2 bag (sqlite3)".
    pub fn description(self) -> &'static str {
        match self {
            LogFormat::Carmen => "a CARMEN log",
            LogFormat::ScanCsv => "a scans CSV",
            LogFormat::Pedestrians => "a pedestrian trajectory file",
            LogFormat::Mcap => "a ROS 2 bag (MCAP)",
            LogFormat::Db3 => "a ROS 2 bag (sqlite3)",
        }
    }
}

/// The beam directions of a scan, in the ROS convention (0 ahead, counter-clockwise).
#[derive(Debug, Clone, PartialEq)]
pub enum BeamLayout {
    /// Beam `i` at `angle_min_rad + i * angle_increment_rad`.
    Uniform {
        /// Direction of the first beam, radians.
        angle_min_rad: f64,
        /// Step between beams, radians (negative for clockwise scanners).
        angle_increment_rad: f64,
    },
    /// One direction per beam, radians (shared between the scans of one sensor).
    Bearings(Arc<[f64]>),
}

/// One laser scan of a log.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanRecord {
    /// 1-based line number in the log.
    pub line: u64,
    /// Time stamp, seconds (substituted for all-zero stamps, see the module docs).
    pub stamp_s: f64,
    /// One range per beam, metres; may hold NaN, infinite, zero or max-range readings.
    pub ranges_m: Vec<f32>,
    /// The beam directions.
    pub layout: BeamLayout,
    /// Ranges below this are invalid, metres.
    pub range_min_m: f64,
    /// Ranges at or above this are "no return", metres.
    pub range_max_m: f64,
    /// The world pose of the **sensor** when the log carries one (CARMEN's laser pose).
    pub pose: Option<Pose2>,
}

impl ScanRecord {
    /// The scanner geometry of this scan, with the sensor as the robot frame (identity mount):
    /// project the ranges from [`ScanRecord::pose`].
    ///
    /// Errors: the layout or range limits are invalid (see [`ScanGeometry::ros_uniform`]).
    pub fn geometry(&self) -> grovemap::Result<ScanGeometry> {
        match &self.layout {
            BeamLayout::Uniform {
                angle_min_rad,
                angle_increment_rad,
            } => ScanGeometry::ros_uniform(
                *angle_min_rad,
                *angle_increment_rad,
                self.ranges_m.len(),
                self.range_min_m,
                self.range_max_m,
                Pose2::identity(),
            ),
            BeamLayout::Bearings(b) => ScanGeometry::from_bearings(
                BearingConvention::Ros,
                b,
                self.range_min_m,
                self.range_max_m,
                Pose2::identity(),
            ),
        }
    }

    /// Whether `geometry` (from [`ScanRecord::geometry`] of an earlier scan) fits this scan
    /// too: same beam count, layout and range limits. Lets a caller build the geometry once
    /// per sensor.
    pub fn same_geometry(&self, other: &ScanRecord) -> bool {
        self.ranges_m.len() == other.ranges_m.len()
            && self.layout == other.layout
            && self.range_min_m == other.range_min_m
            && self.range_max_m == other.range_max_m
    }
}

/// One odometry message of a log: the robot's pose at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdomRecord {
    /// 1-based line number in the log.
    pub line: u64,
    /// Time stamp, seconds.
    pub stamp_s: f64,
    /// The robot's world pose.
    pub pose: Pose2,
}

/// One observed person of a pedestrian trajectory file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PersonRecord {
    /// 1-based line number in the file.
    pub line: u64,
    /// The person (track) id of the file.
    pub person_id: u64,
    /// Where and when, tagged with `person_id mod 65536`.
    pub observation: Observation,
}

/// One record of a log.
#[derive(Debug, Clone, PartialEq)]
pub enum LogRecord {
    /// A laser scan.
    Scan(ScanRecord),
    /// An odometry pose.
    Odometry(OdomRecord),
    /// An observed person (pedestrian files).
    Person(PersonRecord),
}

impl LogRecord {
    /// The 1-based line number the record came from.
    pub fn line(&self) -> u64 {
        match self {
            LogRecord::Scan(s) => s.line,
            LogRecord::Odometry(o) => o.line,
            LogRecord::Person(p) => p.line,
        }
    }
}

/// How to read a log.
#[derive(Debug, Clone, PartialEq)]
pub struct LogOptions {
    /// Make every recoverable problem an error (default: count and skip).
    pub strict: bool,
    /// Maximum range for scans whose log does not give one (CARMEN `FLASER`); overrides the
    /// log's `robot_front_laser_max`. Default: see [`DEFAULT_CARMEN_RANGE_MAX_M`].
    pub range_max_m: Option<f64>,
    /// The period assumed between scans whose time stamps are all zero, seconds (default 1).
    pub nominal_period_s: f64,
    /// Frame rate of pedestrian files, Hz (default: by file, see the module docs).
    pub frame_rate_hz: Option<f64>,
    /// The scan topic of a ROS 2 bag (default: the first `sensor_msgs/msg/LaserScan` topic).
    pub topic: Option<String>,
    /// The TF frames `(parent, child)` whose transforms on `/tf` are a ROS 2 bag's robot
    /// poses, for odometry frames of other names (`odom_combined -> base_link`). Default:
    /// `odom -> base_link` or `odom -> base_footprint`, also namespaced (see
    /// [`rosbag`](crate::rosbag)). Without it an `Odometry` topic is taken whatever its
    /// frames; with it the named transform is the only pose source (a bag that also has an
    /// `Odometry` topic gives its poses from `/tf`, as asked).
    pub tf_odometry: Option<(String, String)>,
}

impl Default for LogOptions {
    fn default() -> Self {
        Self {
            strict: false,
            range_max_m: None,
            nominal_period_s: 1.0,
            frame_rate_hz: None,
            topic: None,
            tf_odometry: None,
        }
    }
}

/// The kinds of recoverable problem a reader counts and skips.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ProblemKind {
    /// A line that cannot be parsed: too few fields (truncated), a field that is not a number,
    /// an impossible value, text that is not UTF-8.
    Malformed,
    /// A scan whose number of ranges does not match its header.
    WrongRangeCount,
    /// A pose, position or time stamp that is NaN or infinite.
    NonFinite,
    /// A scan stamped earlier than the previous scan.
    TimeBackwards,
}

/// One recoverable problem: where and what.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogProblem {
    /// What kind of problem.
    pub kind: ProblemKind,
    /// 1-based line number.
    pub line: u64,
    /// What is wrong.
    pub message: String,
    /// The file.
    pub path: PathBuf,
}

impl std::fmt::Display for LogProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}: {}", self.path.display(), self.line, self.message)
    }
}

/// What a [`LogReader`] has read so far: records per type, lines skipped and why, quirks.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LogReport {
    /// Lines read (comments and blank lines included).
    pub lines: u64,
    /// Scan records returned.
    pub scans: u64,
    /// Odometry records returned.
    pub odometry: u64,
    /// Person records returned.
    pub people: u64,
    /// CARMEN `PARAM` lines.
    pub params: u64,
    /// Other messages, skipped, by their first word (CARMEN `NEFF`, `SYNC`, ...).
    pub other: BTreeMap<String, u64>,
    /// Lines skipped as malformed.
    pub malformed: u64,
    /// Scans skipped for a wrong number of ranges.
    pub wrong_range_count: u64,
    /// Records skipped for a non-finite pose, position or time.
    pub non_finite: u64,
    /// Scans skipped because they are stamped earlier than the previous scan.
    pub time_backwards: u64,
    /// Pedestrian rows earlier than the previous row (kept: files sorted by track).
    pub people_time_backwards: u64,
    /// Scans whose all-zero time stamp was replaced (see the module docs).
    pub substituted_stamps: u64,
    /// Odometry records whose all-zero time stamp was replaced by the last scan's.
    pub substituted_odometry_stamps: u64,
    /// NaN or infinite ranges in the returned scans (dropped later, per beam).
    pub non_finite_ranges: u64,
    /// The first [`MAX_REPORTED_PROBLEMS`] problems.
    pub problems: Vec<LogProblem>,
    /// The frame rate that turned a pedestrian file's frame numbers into seconds (known once
    /// its first row is read).
    pub frame_rate: Option<FrameRate>,
    /// Scans of a ROS 2 bag whose frame has no chain of transforms up to the robot frame, by
    /// frame: they are posed as if the scanner sat at the robot frame's origin (see
    /// [`rosbag`](crate::rosbag), "Sensor mount").
    pub unmounted_frames: BTreeMap<String, u64>,
    /// The TF transforms of a ROS 2 bag, child frame to parent frame, as last seen (at most
    /// [`MAX_REPORTED_TRANSFORMS`]): what to name in [`LogOptions::tf_odometry`].
    pub transforms: BTreeMap<String, String>,
    /// The scan topic a ROS 2 bag was read from (the one asked for, or the first LaserScan).
    pub scan_topic: Option<String>,
    /// Where a ROS 2 bag's robot poses came from: `"TOPIC (nav_msgs/msg/Odometry, FRAME ->
    /// CHILD)"` or `"/tf PARENT -> CHILD"`; the poses, and so the map, are in that parent
    /// frame (a bag's `map -> odom` is not applied).
    pub pose_source: Option<String>,
    /// Scans whose stamp ran ahead of the scans around it (CARMEN, scans CSV and ROS 2 bags; the first
    /// [`MAX_REPORTED_PROBLEMS`]): the clock is taken back once the following scans disown
    /// the jump (see [`ClockGlitch`]).
    pub clock_glitches: Vec<ClockGlitch>,
}

/// Scans stamped ahead of their neighbours (one, or a burst of up to [`MAX_GLITCH_BURST`] in a
/// row): after them, [`CLOCK_GLITCH_CONFIRM`] scans in a row went back to before their stamps
/// while continuing the clock of the scans before them. Without this, every scan after one
/// bad stamp would be "earlier than the previous scan" and skipped. The glitched scans
/// themselves are returned **restamped** with [`ClockGlitch::estimated_stamp`], between the
/// scan before them and the one the clock resumed at (their stamps as logged would be far
/// ahead of the scans around them: under a half-life store their hits would hardly ever be
/// forgotten); from a ROS 2 bag without a pose, as none is known at a wrong stamp. The scans
/// between them and the one the clock resumed at are skipped as going back.
///
/// To restamp them, the CARMEN and scans-CSV readers hold each scan (and the records after
/// it) until [`MAX_GLITCH_BURST`] + 1 later scans are read, the longest a glitch can take to
/// be confirmed, or [`MAX_HELD_RECORDS`] records are waiting; a bag's scans wait for their
/// poses anyway.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockGlitch {
    /// The line of the (first) scan that ran ahead.
    pub line: u64,
    /// Its stamp, s.
    pub stamp_s: f64,
    /// How many scans in a row ran ahead (1 for a single glitch).
    pub scans: u32,
    /// The stamp of the last scan before them, s (`None` when the glitch was the first scan).
    pub before_s: Option<f64>,
    /// The line of the last scan before them (`None` when the glitch was the first scan).
    pub before_line: Option<u64>,
    /// The line at which the clock resumed, and its stamp, s.
    pub resumed_line: u64,
    /// The stamp the clock resumed at, s.
    pub resumed_s: f64,
}

impl ClockGlitch {
    /// The stamp given to the glitched scan at `line`: linear in the line between the scan
    /// before the glitch and the one the clock resumed at, `before_s + (line - before_line) /
    /// (resumed_line - before_line) (resumed_s - before_s)`, so the glitched scans keep their
    /// order and fall between their neighbours; `resumed_s` when the glitch was the first scan.
    ///
    /// ```
    /// use grovemap_io::ClockGlitch;
    /// let g = ClockGlitch {
    ///     line: 11, stamp_s: 5000.0, scans: 1,
    ///     before_s: Some(10.0), before_line: Some(10),
    ///     resumed_line: 14, resumed_s: 10.4,
    /// };
    /// assert!((g.estimated_stamp(11) - 10.1).abs() < 1e-12);
    /// ```
    pub fn estimated_stamp(&self, line: u64) -> f64 {
        match (self.before_s, self.before_line) {
            (Some(b), Some(bl)) if self.resumed_line > bl => {
                let f = (line.clamp(bl, self.resumed_line) - bl) as f64
                    / (self.resumed_line - bl) as f64;
                b + f * (self.resumed_s - b)
            }
            _ => self.resumed_s,
        }
    }
}

/// The most records (scans and the odometry between them) a CARMEN or scans-CSV reader holds
/// back while it waits to see whether a scan's stamp was a clock glitch (see [`ClockGlitch`]);
/// beyond it the oldest scan is passed on as it is.
pub const MAX_HELD_RECORDS: usize = 1 << 16;

/// Scans a held scan waits for (see [`ClockGlitch`]): a glitch is confirmed at the latest by
/// the [`MAX_GLITCH_BURST`]-th accepted scan after its first, so one more is a margin.
const HOLD_SCANS: usize = MAX_GLITCH_BURST + 1;

/// The UTF-8 byte-order mark, which spreadsheets write at the start of a text file.
const UTF8_BOM: &[u8] = b"\xef\xbb\xbf";

/// Whether the fields of a CSV file's first line are a header: its first field is a name, not
/// a number (`nan` and `inf` count as numbers) and with a letter in it (`t`, `x_m`, `time`).
/// A first line whose first field is a bad number (`1.2.3`) is a data line whose problem is
/// reported, not a header that silently drops a row; numbered columns after a named first one
/// (`t,x,...,0,1,2`, as pandas writes them) are still a header.
pub(crate) fn is_header(fields: &[&str]) -> bool {
    fields
        .first()
        .is_some_and(|f| f.parse::<f64>().is_err() && f.chars().any(char::is_alphabetic))
}

/// Records a clock glitch in the report (the first [`MAX_REPORTED_PROBLEMS`]).
pub(crate) fn push_glitch(report: &mut LogReport, glitch: ClockGlitch) {
    if report.clock_glitches.len() < MAX_REPORTED_PROBLEMS {
        report.clock_glitches.push(glitch);
    }
}

/// Scans in a row that must disown a forward jump before it is taken as a glitch.
pub const CLOCK_GLITCH_CONFIRM: u32 = 2;

/// The most scans in a row that ran ahead and can still be taken as one clock glitch; a
/// longer run ahead is the clock itself.
pub const MAX_GLITCH_BURST: usize = 16;

/// The scans' clock of a reader: a scan stamped before the previous one is a problem, except
/// that up to [`MAX_GLITCH_BURST`] scans in a row that ran ahead are taken as a glitch once
/// [`CLOCK_GLITCH_CONFIRM`] later scans in a row continue the clock from before them (a single
/// first scan ahead of the rest, too).
#[derive(Debug, Default)]
pub(crate) struct ScanClock {
    /// The last accepted stamps and their lines, oldest first (at most `MAX_GLITCH_BURST + 1`).
    recent: std::collections::VecDeque<(f64, u64)>,
    /// Whether `recent` still holds the first accepted scan of the log.
    from_start: bool,
    /// Whether any scan was accepted.
    started: bool,
    /// Scans refused in a row that continue the clock from `recent[anchor]` (`None`: from
    /// before the first scan), the anchor, and the latest's stamp.
    disowning: (u32, Option<usize>, f64),
}

impl ScanClock {
    /// The last accepted stamp.
    pub(crate) fn last(&self) -> Option<f64> {
        self.recent.back().map(|&(t, _)| t)
    }

    fn accept(&mut self, t: f64, line: u64) {
        if !self.started {
            (self.started, self.from_start) = (true, true);
        }
        self.recent.push_back((t, line));
        if self.recent.len() > MAX_GLITCH_BURST + 1 {
            self.recent.pop_front();
            self.from_start = false;
        }
        self.disowning = (0, None, f64::NEG_INFINITY);
    }

    /// Whether the scan at `line` stamped `t` goes on: `Ok(None)` it does, `Ok(Some(glitch))`
    /// it does and the accepted scans after the one it continues were a glitch, `Err` it is
    /// earlier than the previous scan (the problem's message says so).
    pub(crate) fn admit(&mut self, t: f64, line: u64) -> Result<Option<ClockGlitch>, Problem> {
        let Some(&(last, _)) = self.recent.back() else {
            self.accept(t, line);
            return Ok(None);
        };
        if t >= last {
            self.accept(t, line);
            return Ok(None);
        }
        let backwards = || {
            Problem::new(
                ProblemKind::TimeBackwards,
                format!(
                    "time goes backwards: the scan is stamped {t} s, {:.6} s before the previous scan ({last} s)",
                    last - t
                ),
            )
        };
        // The scan it continues: the latest accepted one stamped at or before it. Before the
        // first scan only when that one alone ran ahead.
        let anchor = match self.recent.iter().rposition(|&(s, _)| s <= t) {
            Some(k) => Some(k),
            None if self.from_start && self.recent.len() == 1 => None,
            None => {
                self.disowning = (0, None, f64::NEG_INFINITY);
                return Err(backwards());
            }
        };
        let (count, previous, latest) = self.disowning;
        let count = if count > 0 && previous == anchor && t >= latest {
            count + 1
        } else {
            1
        };
        self.disowning = (count, anchor, t);
        if count < CLOCK_GLITCH_CONFIRM {
            return Err(backwards());
        }
        let first = anchor.map_or(0, |k| k + 1);
        let (stamp_s, glitch_line) = self.recent[first];
        let glitch = ClockGlitch {
            line: glitch_line,
            stamp_s,
            scans: (self.recent.len() - first) as u32,
            before_s: anchor.map(|k| self.recent[k].0),
            before_line: anchor.map(|k| self.recent[k].1),
            resumed_line: line,
            resumed_s: t,
        };
        self.recent.truncate(first);
        // The log's first scan, if it was the glitch, is no longer among the recent ones.
        self.from_start &= first > 0;
        self.accept(t, line);
        Ok(Some(glitch))
    }
}

/// The most TF child frames [`LogReport::transforms`] lists.
pub const MAX_REPORTED_TRANSFORMS: usize = 64;

/// The frame rate of a pedestrian file and why it was chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameRate {
    /// Frames per second: time = frame / `hz`.
    pub hz: f64,
    /// Why this rate: `"given"` ([`LogOptions::frame_rate_hz`]) or the default that applied
    /// (see the module docs).
    pub rule: &'static str,
}

impl LogReport {
    /// Lines skipped because of a problem (all kinds).
    pub fn skipped(&self) -> u64 {
        self.malformed + self.wrong_range_count + self.non_finite + self.time_backwards
    }
}

/// A problem found while parsing one line: what kind and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Problem {
    kind: ProblemKind,
    message: String,
    /// The rest of the file cannot be read right (a header that names columns it does not
    /// know): an [`Error::Log`], not a line skipped.
    fatal: bool,
}

impl Problem {
    pub(crate) fn malformed(message: impl Into<String>) -> Self {
        Self::new(ProblemKind::Malformed, message)
    }

    pub(crate) fn new(kind: ProblemKind, message: impl Into<String>) -> Self {
        Self {
            kind,
            message: message.into(),
            fatal: false,
        }
    }

    /// A problem that ends the read: every line after it would be misread.
    pub(crate) fn fatal(message: impl Into<String>) -> Self {
        Self {
            fatal: true,
            ..Self::malformed(message)
        }
    }
}

/// The outcome of one line: a record, nothing (comment, skipped message), or a problem.
pub(crate) type LineResult = std::result::Result<Option<LogRecord>, Problem>;

/// Where records come from: lines and their parser, or a bag.
#[derive(Debug)]
enum Input<R> {
    Lines { reader: R, parser: Parser },
    Bag(Box<rosbag::BagStream<R>>),
}

/// The per-format parsers.
#[derive(Debug)]
enum Parser {
    Carmen(carmen::CarmenParser),
    ScanCsv(scan_csv::ScanCsvParser),
    Pedestrians(pedestrians::PedestrianParser),
}

/// A streaming reader of one log: an iterator of `Result<LogRecord>`, one line at a time.
///
/// A CARMEN or scans-CSV scan is returned once [`MAX_GLITCH_BURST`] + 1 later scans have been
/// read (or [`MAX_HELD_RECORDS`] records wait behind it), so that a clock glitch found after
/// it can still restamp it (see [`ClockGlitch`]); the records keep the log's order, and
/// [`LogReader::report`] counts what has been read, a little ahead of what has been returned.
///
/// ```
/// use grovemap_io::{LogFormat, LogOptions, LogReader, LogRecord};
/// let text = "# a CARMEN log\nODOM 1 2 0.5 0 0 0 10.0 host 10.0\nFLASER 2 1.0 2.0 1 2 0.5 1 2 0.5 10.1 host 10.1\nNEFF 3\nFLASER 2 1.0\n";
/// let mut log = LogReader::new(text.as_bytes(), "demo.log".as_ref(), LogFormat::Carmen, LogOptions::default())?;
/// let records: Vec<LogRecord> = log.by_ref().collect::<Result<_, _>>()?;
/// assert_eq!(records.len(), 2);
/// let LogRecord::Scan(scan) = &records[1] else { panic!() };
/// assert_eq!((scan.line, scan.ranges_m.len()), (3, 2));
/// let report = log.report();
/// assert_eq!((report.other["NEFF"], report.malformed), (1, 1));
/// assert!(report.problems[0].to_string().starts_with("demo.log:5: "));
/// # Ok::<(), grovemap_io::Error>(())
/// ```
#[derive(Debug)]
pub struct LogReader<R> {
    input: Input<R>,
    path: PathBuf,
    total_bytes: Option<u64>,
    format: LogFormat,
    strict: bool,
    buf: Vec<u8>,
    /// The length of the line just read, bytes, when it was longer than [`MAX_LINE_BYTES`]
    /// (`buf` is then empty).
    overlong: Option<u64>,
    bytes_read: u64,
    line: u64,
    done: bool,
    report: LogReport,
    /// Records read but not yet returned: each scan waits until its stamp can no longer turn
    /// out to be a clock glitch (see [`ClockGlitch`]); CARMEN and scans CSV only.
    held: std::collections::VecDeque<LogRecord>,
    /// Scans among `held`.
    held_scans: usize,
    /// The error that ended the reading, returned once the held records are.
    pending_error: Option<Error>,
    /// Whether the format was recognised ([`LogReader::open`] without one) rather than given.
    format_guessed: bool,
    /// CARMEN: lines that start with a CARMEN message name but could not be read.
    carmen_unreadable: u64,
    /// The first line that could not be read, and why.
    first_unreadable: Option<(u64, String)>,
}

impl LogReader<BufReader<File>> {
    /// Opens a log file; `format: None` recognises it with [`sniff_format`]. A ROS 2 bag may
    /// also be given as its directory or its `metadata.yaml` (see [`rosbag`]).
    ///
    /// Errors: the file cannot be opened or read; its format is not recognised; a bag's
    /// storage cannot be read ([`Error::BagStorage`]) or lacks the chosen topic
    /// ([`Error::Bag`]).
    pub fn open(path: &Path, format: Option<LogFormat>, options: LogOptions) -> Result<Self> {
        let guessed = format.is_none();
        let mut reader = Self::open_as(path, format, options)?;
        reader.format_guessed = guessed;
        Ok(reader)
    }

    /// [`LogReader::open`], the format not yet marked as guessed.
    fn open_as(path: &Path, format: Option<LogFormat>, options: LogOptions) -> Result<Self> {
        let format = match format {
            Some(f) => f,
            // The caller lets the format be chosen: it can be told it.
            None => sniff(
                path,
                " (give the format explicitly: --format carmen, csv, pedestrians or mcap)",
            )?,
        };
        let bag = match format {
            LogFormat::Mcap | LogFormat::Db3 => rosbag::resolve(path)?,
            _ => None,
        };
        if format == LogFormat::Db3 {
            let bag = bag.unwrap_or_else(|| rosbag::BagFiles {
                storage: rosbag::Storage::Sqlite3,
                files: vec![path.to_path_buf()],
                metadata: None,
                metadata_path: None,
            });
            return Self::open_db3(bag, path, options);
        }
        let (file_path, rest) = match &bag {
            Some(b) if b.storage == rosbag::Storage::Mcap && !b.files.is_empty() => {
                (b.files[0].clone(), b.files[1..].to_vec())
            }
            Some(b) => {
                return Err(Error::BagStorage {
                    message: format!(
                        "not an MCAP bag (storage files: {})",
                        b.files
                            .iter()
                            .map(|f| f.display().to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                    path: path.to_path_buf(),
                });
            }
            None => (path.to_path_buf(), Vec::new()),
        };
        let open = |f: &Path| File::open(f).map(|f| BufReader::with_capacity(64 * 1024, f));
        let file = open(&file_path).map_err(|source| Error::Io {
            action: "opening",
            source,
            path: file_path.clone(),
        })?;
        let reader = if rest.is_empty() {
            let total = file.get_ref().metadata().ok().map(|m| m.len());
            let mut reader = Self::new(file, path, format, options)?;
            reader.total_bytes = total;
            reader
        } else {
            // A split MCAP bag: its files in turn.
            Self::check_options(&options)?;
            let total = files_len(std::iter::once(&file_path).chain(&rest));
            let stream = rosbag::BagStream::split(file, rest, open, path, &options);
            let mut reader =
                Self::with_input(Input::Bag(Box::new(stream)), path, format, options.strict);
            reader.total_bytes = Some(total);
            reader
        };
        Ok(reader)
    }

    /// A sqlite3 bag.
    #[cfg(feature = "db3")]
    fn open_db3(bag: rosbag::BagFiles, path: &Path, options: LogOptions) -> Result<Self> {
        Self::check_options(&options)?;
        if bag.storage != rosbag::Storage::Sqlite3 {
            return Err(Error::BagStorage {
                message: "an MCAP bag, not sqlite3: read it with the mcap format".to_owned(),
                path: path.to_path_buf(),
            });
        }
        let total = files_len(&bag.files);
        let stream = rosbag::BagStream::open_db3(bag, path, &options)?;
        let mut reader = Self::with_input(
            Input::Bag(Box::new(stream)),
            path,
            LogFormat::Db3,
            options.strict,
        );
        reader.total_bytes = Some(total);
        Ok(reader)
    }

    /// A sqlite3 bag, in a build without the `db3` feature.
    #[cfg(not(feature = "db3"))]
    fn open_db3(_bag: rosbag::BagFiles, path: &Path, _options: LogOptions) -> Result<Self> {
        Err(Error::UnknownLogFormat {
            message: "a ROS 2 bag in the sqlite3 storage (.db3), and this build of grovemap-io \
                      has no db3 feature: rebuild with it, or convert the bag to MCAP"
                .to_owned(),
            path: path.to_path_buf(),
        })
    }
}

impl<R> LogReader<R> {
    /// The format being read.
    pub fn format(&self) -> LogFormat {
        self.format
    }

    /// The file being read (as given).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The size of the input in bytes when it is known (files opened with
    /// [`LogReader::open`]; for a `.db3` bag, the sum of its files), for progress bars.
    pub fn total_bytes(&self) -> Option<u64> {
        self.total_bytes
    }

    /// Bytes consumed so far (for progress bars; for a `.db3` bag, estimated from the
    /// messages read).
    pub fn bytes_read(&self) -> u64 {
        match &self.input {
            Input::Lines { .. } => self.bytes_read,
            Input::Bag(b) => b.bytes_read(),
        }
    }

    /// What has been read so far; complete once the iterator has ended.
    pub fn report(&self) -> &LogReport {
        &self.report
    }
}

impl<R: BufRead> LogReader<R> {
    /// A reader of `format` over `reader`; `path` names the source in messages and decides
    /// the default frame rate of pedestrian files.
    ///
    /// Errors: an option is out of range (a non-positive period, frame rate or range).
    pub fn new(reader: R, path: &Path, format: LogFormat, options: LogOptions) -> Result<Self> {
        Self::check_options(&options)?;
        let parser = match format {
            LogFormat::Carmen => Parser::Carmen(carmen::CarmenParser::new(&options)),
            LogFormat::ScanCsv => Parser::ScanCsv(scan_csv::ScanCsvParser::default()),
            LogFormat::Pedestrians => {
                Parser::Pedestrians(pedestrians::PedestrianParser::new(&options, path))
            }
            LogFormat::Mcap => {
                return Ok(Self::with_input(
                    Input::Bag(Box::new(rosbag::BagStream::new(reader, path, &options))),
                    path,
                    format,
                    options.strict,
                ));
            }
            LogFormat::Db3 => {
                return Err(Error::Invalid {
                    what: "log reader",
                    message: format!(
                        "{}: a .db3 bag is read from its files: use LogReader::open",
                        path.display()
                    ),
                });
            }
        };
        Ok(Self::with_input(
            Input::Lines { reader, parser },
            path,
            format,
            options.strict,
        ))
    }
}

impl<R> LogReader<R> {
    /// Errors: an option is out of range.
    fn check_options(options: &LogOptions) -> Result<()> {
        let invalid = |message: String| Error::Invalid {
            what: "log options",
            message,
        };
        if !(options.nominal_period_s.is_finite() && options.nominal_period_s > 0.0) {
            return Err(invalid(format!(
                "the nominal period must be a positive finite number of seconds, got {}",
                show(options.nominal_period_s)
            )));
        }
        if let Some(r) = options.range_max_m
            && !(r.is_finite() && r > 0.0)
        {
            return Err(invalid(format!(
                "the maximum range must be a positive finite number of metres, got {}",
                show(r)
            )));
        }
        if let Some(f) = options.frame_rate_hz
            && !(f.is_finite() && f > 0.0)
        {
            return Err(invalid(format!(
                "the frame rate must be a positive finite number of Hz, got {}",
                show(f)
            )));
        }
        Ok(())
    }

    fn with_input(input: Input<R>, path: &Path, format: LogFormat, strict: bool) -> Self {
        Self {
            input,
            path: path.to_path_buf(),
            total_bytes: None,
            format,
            strict,
            buf: Vec::with_capacity(4096),
            overlong: None,
            bytes_read: 0,
            line: 0,
            done: false,
            held: std::collections::VecDeque::new(),
            held_scans: 0,
            pending_error: None,
            format_guessed: false,
            carmen_unreadable: 0,
            first_unreadable: None,
            report: LogReport::default(),
        }
    }
}

impl<R: BufRead> LogReader<R> {
    /// Reads the next line into `buf`; `Ok(false)` at the end of the input.
    fn read_line(&mut self) -> Result<bool> {
        self.buf.clear();
        self.overlong = None;
        let Input::Lines { reader, .. } = &mut self.input else {
            return Ok(false);
        };
        let io = |source| Error::Io {
            action: "reading",
            source,
            path: self.path.clone(),
        };
        // At most MAX_LINE_BYTES and its line end are held; the rest of a longer line is
        // skipped unread.
        let mut n = reader
            .by_ref()
            .take(MAX_LINE_BYTES as u64 + 1)
            .read_until(b'\n', &mut self.buf)
            .map_err(io)?;
        if self.buf.len() > MAX_LINE_BYTES && self.buf.last() != Some(&b'\n') {
            n += reader.skip_until(b'\n').map_err(io)?;
            self.buf.clear();
            self.overlong = Some(n as u64);
        }
        self.bytes_read += n as u64;
        if n == 0 {
            return Ok(false);
        }
        self.line += 1;
        self.report.lines += 1;
        while matches!(self.buf.last(), Some(b'\n' | b'\r')) {
            self.buf.pop();
        }
        // A byte-order mark (spreadsheets write one) is not part of the first line.
        if self.line == 1 && self.buf.starts_with(UTF8_BOM) {
            self.buf.drain(..UTF8_BOM.len());
        }
        Ok(true)
    }

    /// Counts a returned record in the report.
    fn tally(&mut self, record: &LogRecord) {
        let r = &mut self.report;
        match record {
            LogRecord::Scan(s) => {
                r.scans += 1;
                r.non_finite_ranges += s.ranges_m.iter().filter(|x| !x.is_finite()).count() as u64;
            }
            LogRecord::Odometry(_) => r.odometry += 1,
            LogRecord::Person(_) => r.people += 1,
        }
    }

    /// Counts a problem; in strict mode turns it into an error.
    fn problem(&mut self, p: Problem) -> Result<()> {
        let r = &mut self.report;
        match p.kind {
            ProblemKind::Malformed => r.malformed += 1,
            ProblemKind::WrongRangeCount => r.wrong_range_count += 1,
            ProblemKind::NonFinite => r.non_finite += 1,
            ProblemKind::TimeBackwards => r.time_backwards += 1,
        }
        if self.strict || p.fatal {
            return Err(Error::Log {
                line: self.line,
                message: p.message,
                path: self.path.clone(),
            });
        }
        if r.problems.len() < MAX_REPORTED_PROBLEMS {
            r.problems.push(LogProblem {
                kind: p.kind,
                line: self.line,
                message: format!("{}; skipped", p.message),
                path: self.path.clone(),
            });
        }
        Ok(())
    }

    /// At the end of a text log: an error when it gave nothing usable (see
    /// [`Error::UnusableLog`]): an empty file, no scan or person record, a CARMEN file without
    /// any CARMEN message, or more than [`UNUSABLE_RATIO`] lines that could not be read for
    /// every record.
    fn check_usable(&self) -> Result<()> {
        let r = &self.report;
        let records = r.scans + r.people + r.odometry;
        let unreadable = r.malformed + r.wrong_range_count + r.non_finite;
        let format = self.format.name();
        let hint = if self.format_guessed {
            "give --format if the format was guessed wrong, or --strict to stop at the first bad line"
        } else {
            "--strict stops at the first bad line"
        };
        // The first line that could not be read, to start from (by the file's name: the
        // message starts with its path).
        let name = self.path.file_name().unwrap_or(self.path.as_os_str());
        let first = self
            .first_unreadable
            .as_ref()
            .map(|(line, why)| format!("; the first, {}:{line}: {why}", name.display()))
            .unwrap_or_default();
        let carmen_words = r.scans
            + r.odometry
            + r.params
            + r.other
                .iter()
                .filter(|(k, _)| CARMEN_WORDS.contains(&k.as_str()))
                .map(|(_, v)| v)
                .sum::<u64>();
        let message = if r.lines == 0 {
            format!("the file is empty: no record to read as {format}")
        } else if self.format == LogFormat::Carmen
            && carmen_words == 0
            && self.carmen_unreadable > 0
        {
            format!(
                "no CARMEN message of its {} lines could be read: {} of them are CARMEN messages (FLASER, ROBOTLASER1, ODOM, ...) that could not be read{first} ({hint})",
                r.lines, self.carmen_unreadable
            )
        } else if self.format == LogFormat::Carmen && carmen_words == 0 {
            format!(
                "not a CARMEN log: none of its {} lines is a CARMEN message (FLASER, ROBOTLASER1, ODOM, PARAM, ...); {unreadable} could not be read{first} ({hint})",
                r.lines
            )
        } else if r.scans + r.people == 0 {
            let what = match self.format {
                LogFormat::Pedestrians => "pedestrian row",
                _ => "laser scan",
            };
            format!(
                "no {what} in {} lines read as {format} ({} odometry records, {unreadable} lines that could not be read{first}): nothing to map ({hint})",
                r.lines, r.odometry
            )
        } else if unreadable > UNUSABLE_RATIO * records {
            format!(
                "{unreadable} lines could not be read against {records} records read as {format}{first}: this does not look like a {format} file, or it is too damaged to trust ({hint})"
            )
        } else {
            return Ok(());
        };
        Err(Error::UnusableLog {
            message,
            path: self.path.clone(),
        })
    }

    fn next_record(&mut self) -> Result<Option<LogRecord>> {
        loop {
            if let Input::Bag(bag) = &mut self.input {
                let step = bag.step(&mut self.report)?;
                self.report.lines = bag.messages_read();
                match step {
                    rosbag::Step::End => return Ok(None),
                    rosbag::Step::Record(record) => {
                        self.line = record.line();
                        self.tally(&record);
                        return Ok(Some(record));
                    }
                    rosbag::Step::Problem(index, p) => {
                        self.line = index;
                        self.problem(p)?;
                        continue;
                    }
                }
            }
            if !self.read_line()? {
                self.check_usable()?;
                return Ok(None);
            }
            if let Some(bytes) = self.overlong {
                let p = Problem::malformed(format!(
                    "a line of {bytes} bytes, longer than any log line ({MAX_LINE_BYTES} bytes at most): a damaged file?"
                ));
                self.note_unreadable(&p);
                self.problem(p)?;
                continue;
            }
            let result = match std::str::from_utf8(&self.buf) {
                Err(e) => Err(Problem::malformed(format!(
                    "not UTF-8 text (invalid byte at column {})",
                    e.valid_up_to() + 1
                ))),
                Ok(text) => {
                    let (line, report) = (self.line, &mut self.report);
                    match &mut self.input {
                        Input::Lines { parser, .. } => match parser {
                            Parser::Carmen(p) => p.parse_line(line, text, report),
                            Parser::ScanCsv(p) => p.parse_line(line, text, report),
                            Parser::Pedestrians(p) => p.parse_line(line, text, report),
                        },
                        Input::Bag(_) => Ok(None),
                    }
                }
            };
            match result {
                Ok(Some(record)) => {
                    self.tally(&record);
                    return Ok(Some(record));
                }
                Ok(None) => {}
                Err(p) => {
                    self.note_unreadable(&p);
                    self.problem(p)?;
                }
            }
        }
    }

    /// Remembers what [`LogReader::check_usable`] says of the lines that could not be read:
    /// the first of them, and (CARMEN) how many start with a CARMEN message name.
    fn note_unreadable(&mut self, p: &Problem) {
        if p.kind == ProblemKind::TimeBackwards {
            return;
        }
        if self.first_unreadable.is_none() {
            self.first_unreadable = Some((self.line, p.message.clone()));
        }
        let word = self
            .buf
            .split(u8::is_ascii_whitespace)
            .find(|w| !w.is_empty())
            .unwrap_or_default();
        if self.format == LogFormat::Carmen && CARMEN_WORDS.iter().any(|c| c.as_bytes() == word) {
            self.carmen_unreadable += 1;
        }
    }
}

impl<R> LogReader<R> {
    /// The clock glitches the text parser confirmed since the last call.
    fn take_glitches(&mut self) -> Vec<ClockGlitch> {
        match &mut self.input {
            Input::Lines {
                parser: Parser::Carmen(p),
                ..
            } => p.take_glitches(),
            Input::Lines {
                parser: Parser::ScanCsv(p),
                ..
            } => p.take_glitches(),
            _ => Vec::new(),
        }
    }

    /// Holds `record` back (see [`ClockGlitch`]) and restamps the held scans of the glitches
    /// just confirmed.
    fn hold(&mut self, record: LogRecord) {
        if matches!(record, LogRecord::Scan(_)) {
            self.held_scans += 1;
        }
        self.held.push_back(record);
        for g in self.take_glitches() {
            for r in &mut self.held {
                if let LogRecord::Scan(s) = r
                    && (g.line..g.resumed_line).contains(&s.line)
                {
                    s.stamp_s = g.estimated_stamp(s.line);
                }
            }
        }
    }

    /// The next held record that may go: anything before the oldest held scan; that scan
    /// once [`HOLD_SCANS`] scans wait behind it (or [`MAX_HELD_RECORDS`] records do); all of
    /// them at the end (`flush`).
    fn release(&mut self, flush: bool) -> Option<LogRecord> {
        let front_is_scan = matches!(self.held.front()?, LogRecord::Scan(_));
        if front_is_scan
            && !flush
            && self.held_scans <= HOLD_SCANS
            && self.held.len() <= MAX_HELD_RECORDS
        {
            return None;
        }
        if front_is_scan {
            self.held_scans -= 1;
        }
        self.held.pop_front()
    }
}

impl<R: BufRead> Iterator for LogReader<R> {
    type Item = Result<LogRecord>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(r) = self.release(self.done) {
                return Some(Ok(r));
            }
            if self.done {
                return self.pending_error.take().map(Err);
            }
            match self.next_record() {
                Ok(Some(r)) if matches!(self.format, LogFormat::Carmen | LogFormat::ScanCsv) => {
                    self.hold(r);
                }
                Ok(Some(r)) => return Some(Ok(r)),
                Ok(None) => self.done = true,
                Err(e) => {
                    self.done = true;
                    self.pending_error = Some(e);
                }
            }
        }
    }
}

impl<R: BufRead> std::iter::FusedIterator for LogReader<R> {}

/// The CARMEN message names that identify a CARMEN log.
const CARMEN_WORDS: [&str; 10] = [
    "FLASER",
    "RLASER",
    "ROBOTLASER1",
    "ROBOTLASER2",
    "RAWLASER1",
    "ODOM",
    "PARAM",
    "SYNC",
    "TRUEPOS",
    "NEFF",
];

/// The summed lengths of `files`, bytes (0 for one that cannot be read): a bag's size, for
/// progress.
fn files_len<'a>(files: impl IntoIterator<Item = &'a PathBuf>) -> u64 {
    files
        .into_iter()
        .map(|f| std::fs::metadata(f).map_or(0, |m| m.len()))
        .sum()
}

/// The compression a file's first bytes announce, and the tool that undoes it.
fn compression(head: &[u8]) -> Option<(&'static str, &'static str)> {
    const MAGICS: [(&[u8], &str, &str); 4] = [
        (b"\x1f\x8b", "gzip", "gunzip"),
        (b"BZh", "bzip2", "bunzip2"),
        (b"\xfd7zXZ\x00", "xz", "unxz"),
        (b"\x28\xb5\x2f\xfd", "zstd", "unzstd"),
    ];
    MAGICS
        .iter()
        .find(|(magic, ..)| head.starts_with(magic))
        // bzip2's magic is followed by its block size, '1' to '9' (a text line starting
        // "BZh" is not bzip2).
        .filter(|(magic, ..)| {
            *magic != b"BZh" || head.get(3).is_some_and(|b| (b'1'..=b'9').contains(b))
        })
        .map(|&(_, kind, tool)| (kind, tool))
}

/// Recognises a log's format from its first lines (and its name when they do not decide).
///
/// CARMEN: the first message word is a CARMEN message (`FLASER`, `ODOM`, `PARAM`, ...).
/// Pedestrians: a header starting `track_id,` (Edinburgh) or rows of 8 whitespace-separated
/// numbers (`obsmat.txt`). Scans CSV: comma-separated rows (or a header starting `t,`).
/// Otherwise `.log`/`.clf` means CARMEN. ROS 2 bags: the MCAP or SQLite magic, the `.mcap` or
/// `.db3` extension, or a bag directory or `metadata.yaml` (its `storage_identifier` decides).
///
/// Errors: the file cannot be read; nothing matches, or it is not a regular file (a pipe,
/// whose start recognising would consume: give the format) ([`Error::UnknownLogFormat`]); a bag
/// directory's metadata cannot be used ([`Error::BagStorage`]).
pub fn sniff_format(path: &Path) -> Result<LogFormat> {
    sniff(path, "")
}

/// [`sniff_format`], `advice` appended to the message when the format cannot be told.
fn sniff(path: &Path, advice: &str) -> Result<LogFormat> {
    if path.is_dir() || path.file_name().is_some_and(|n| n == rosbag::METADATA_FILE) {
        let bag = rosbag::resolve(path)?;
        return match bag.map(|b| b.storage) {
            Some(rosbag::Storage::Sqlite3) => Ok(LogFormat::Db3),
            Some(rosbag::Storage::Mcap) => Ok(LogFormat::Mcap),
            None => Err(Error::UnknownLogFormat {
                message: "not a ROS 2 bag directory".to_owned(),
                path: path.to_path_buf(),
            }),
        };
    }
    // Recognising a pipe's format would consume what it read of it: the log would then be
    // read without its first lines (a CARMEN log's PARAM lines, a CSV's header), silently.
    if let Ok(meta) = std::fs::metadata(path)
        && !meta.is_file()
    {
        return Err(Error::UnknownLogFormat {
            message: "not a regular file (a pipe or a device): its format cannot be recognised \
                      without consuming the start of it; give the format (--format carmen, \
                      csv, pedestrians or mcap)"
                .to_owned(),
            path: path.to_path_buf(),
        });
    }
    let mut head = Vec::new();
    File::open(path)
        .and_then(|f| f.take(64 * 1024).read_to_end(&mut head))
        .map_err(|source| Error::Io {
            action: "reading",
            source,
            path: path.to_path_buf(),
        })?;
    if head.starts_with(rosbag::MCAP_MAGIC) {
        return Ok(LogFormat::Mcap);
    }
    if head.starts_with(&crate::mapfile::MAP_MAGIC) {
        return Err(Error::UnknownLogFormat {
            message: "a grovemap map file, not a robot log (`grovemap info`, `render`, \
                      `export` and `query --map` read it; `grovemap map --append` adds a log \
                      to it)"
                .to_owned(),
            path: path.to_path_buf(),
        });
    }
    if let Some((kind, tool)) = compression(&head) {
        return Err(Error::UnknownLogFormat {
            message: format!(
                "a {kind}-compressed file: logs are read uncompressed; decompress it first \
                 ({tool}), or pipe it in with --format (e.g. `{tool} -c FILE | grovemap map \
                 --input /dev/stdin --format carmen ...`)"
            ),
            path: path.to_path_buf(),
        });
    }
    let ext = path.extension().and_then(|e| e.to_str());
    if head.starts_with(rosbag::SQLITE_MAGIC) || ext == Some("db3") {
        return Ok(LogFormat::Db3);
    }
    if ext == Some("mcap") {
        return Ok(LogFormat::Mcap);
    }
    let carmen_by_name = matches!(ext, Some("log" | "clf"));
    let expected = "expected CARMEN messages, a scans CSV or pedestrian rows";
    let body = head.strip_prefix(UTF8_BOM).unwrap_or(&head);
    // Binary bytes are never echoed, and never guessed to be a text format.
    if let Some(prefix) = binary_prefix(body)
        && !carmen_by_name
    {
        return Err(Error::UnknownLogFormat {
            message: format!(
                "a binary file (it starts with the bytes {prefix}), not a text log: {expected}{advice}"
            ),
            path: path.to_path_buf(),
        });
    }
    let text = String::from_utf8_lossy(body);
    let first = text
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#') && !l.starts_with('%'));
    if let Some(line) = first {
        let word = line.split_whitespace().next().unwrap_or_default();
        if CARMEN_WORDS.contains(&word) {
            return Ok(LogFormat::Carmen);
        }
        if line.starts_with("Properties.") || line.starts_with("TRACK.") {
            return Err(Error::UnknownLogFormat {
                message: "the MATLAB-syntax Edinburgh Forum tracks are not read: use the CSV \
                          conversion (track_id,frame,x_px,y_px,x_m,y_m), tracks.01Aug.csv"
                    .to_owned(),
                path: path.to_path_buf(),
            });
        }
        let lower = line.to_ascii_lowercase();
        if lower.starts_with("track_id,") {
            return Ok(LogFormat::Pedestrians);
        }
        if line.contains(',') {
            return Ok(LogFormat::ScanCsv);
        }
        let fields: Vec<&str> = line.split_whitespace().collect();
        if fields.len() == 8 && fields.iter().all(|f| f.parse::<f64>().is_ok()) {
            return Ok(LogFormat::Pedestrians);
        }
    }
    if carmen_by_name {
        return Ok(LogFormat::Carmen);
    }
    let message = match first {
        // An empty file has no format to give.
        None if body.iter().all(u8::is_ascii_whitespace) => {
            "the file is empty: it has no line to tell the log format from".to_owned()
        }
        None => format!("cannot tell the log format: it holds only comments ({expected}){advice}"),
        Some(line) => format!(
            "cannot tell the log format from its first line {}: {expected}{advice}",
            quote(line)
        ),
    };
    Err(Error::UnknownLogFormat {
        message,
        path: path.to_path_buf(),
    })
}

/// The first bytes of `head` in hex (at most 16) when its first line is not text: not UTF-8,
/// or holding control characters other than tabs and line ends (a NUL, say).
fn binary_prefix(head: &[u8]) -> Option<String> {
    let line = head.split(|&b| b == b'\n').next().unwrap_or_default();
    let not_utf8 = std::str::from_utf8(line).is_err_and(|e| e.error_len().is_some());
    let control = line
        .iter()
        .any(|&b| b.is_ascii_control() && !matches!(b, b'\t' | b'\r' | 0x0c));
    (not_utf8 || control).then(|| {
        let hex: Vec<String> = head.iter().take(16).map(|b| format!("{b:02x}")).collect();
        let more = if head.len() > 16 { " ..." } else { "" };
        format!("{}{more}", hex.join(" "))
    })
}

/// The largest time stamp magnitude a reader accepts, seconds (about 31,700 years: Unix
/// time in seconds is below 2e9; a stamp in nanoseconds, about 1.7e18, is refused rather than
/// stored as a time far beyond what a map's `f32` times can hold). The store's own bound,
/// [`grovemap::store::MAX_TIME_S`].
pub const MAX_TIME_S: f64 = grovemap::store::MAX_TIME_S;

/// The largest coordinate magnitude of a pose or a position a reader accepts, metres: the
/// bound the core puts on grove positions ([`grovemap::grove::MAX_COORDINATE_M`], 1e8 m, more
/// than any projected coordinate system needs).
pub const MAX_COORDINATE_M: f64 = grovemap::grove::MAX_COORDINATE_M;

/// The largest heading magnitude a reader accepts, radians (about 1,600 turns: room for an
/// odometry heading that is never wrapped, not for garbage such as `1e10`). Headings are
/// passed on as given, not wrapped.
pub const MAX_HEADING_RAD: f64 = 1.0e4;

/// How far a scan's beam directions may reach, radians: one turn (plus rounding) either side
/// of ahead, and a field of view of at most one turn.
const MAX_BEAM_ANGLE_RAD: f64 = grovemap::scan::MAX_BEAM_ANGLE_RAD;

/// How many characters of a field a problem message echoes.
const ECHO_CHARS: usize = 40;

/// A field quoted for a message, cut to [`ECHO_CHARS`] characters (binary garbage can make
/// a "field" thousands of bytes long).
pub(crate) fn quote(field: &str) -> String {
    let mut chars = field.chars();
    let head: String = chars.by_ref().take(ECHO_CHARS).collect();
    let rest = chars.count();
    if rest == 0 {
        format!("{head:?}")
    } else {
        format!("{head:?} (and {rest} more characters)")
    }
}

/// A number for a message: as written for ordinary magnitudes, in exponent form for huge or
/// tiny ones (`1e300` rather than 301 digits).
pub(crate) fn show(v: f64) -> String {
    if v == 0.0 || (1e-4..1e6).contains(&v.abs()) || !v.is_finite() {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Parses a field as a finite `f64`, naming it in the problem.
pub(crate) fn number(field: &str, what: &str) -> std::result::Result<f64, Problem> {
    match field.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(v) => Err(Problem::new(
            ProblemKind::NonFinite,
            format!("{what} is {v}, expected a finite number"),
        )),
        Err(_) => Err(Problem::malformed(format!(
            "{what} is not a number: {}",
            quote(field)
        ))),
    }
}

/// Parses a finite number whose magnitude is at most `limit` (`unit` names it in messages).
fn bounded(field: &str, what: &str, limit: f64, unit: &str) -> std::result::Result<f64, Problem> {
    let v = number(field, what)?;
    if v.abs() > limit {
        return Err(Problem::malformed(format!(
            "{what} is {v:e} {unit}, beyond the {limit:e} {unit} a reader accepts"
        )));
    }
    Ok(v)
}

/// Parses a time stamp: finite, at most [`MAX_TIME_S`] in magnitude.
pub(crate) fn time(field: &str, what: &str) -> std::result::Result<f64, Problem> {
    bounded(field, what, MAX_TIME_S, "s")
}

/// Checks a computed time (a frame number over a frame rate) like [`time`].
pub(crate) fn check_time(t_s: f64, what: &str) -> std::result::Result<f64, Problem> {
    if !t_s.is_finite() || t_s.abs() > MAX_TIME_S {
        return Err(Problem::malformed(format!(
            "{what} gives a time of {t_s:e} s, beyond the {MAX_TIME_S:e} s a reader accepts"
        )));
    }
    Ok(t_s)
}

/// Parses a coordinate: finite, at most [`MAX_COORDINATE_M`] in magnitude.
pub(crate) fn coordinate(field: &str, what: &str) -> std::result::Result<f64, Problem> {
    bounded(field, what, MAX_COORDINATE_M, "m")
}

/// Parses a heading: finite, at most [`MAX_HEADING_RAD`] in magnitude.
pub(crate) fn heading(field: &str, what: &str) -> std::result::Result<f64, Problem> {
    bounded(field, what, MAX_HEADING_RAD, "rad")
}

/// Parses a pose `x y theta` (see [`coordinate`] and [`heading`]); `what` prefixes the names.
pub(crate) fn pose(fields: [&str; 3], what: &str) -> std::result::Result<Pose2, Problem> {
    Ok(Pose2::new(
        coordinate(fields[0], &format!("{what}x"))?,
        coordinate(fields[1], &format!("{what}y"))?,
        heading(fields[2], &format!("{what}theta"))?,
    ))
}

/// Checks a uniform beam layout of `n` beams: the first and last directions within a turn of
/// ahead, the field of view at most a turn, a non-zero increment.
pub(crate) fn check_beams(
    angle_min_rad: f64,
    angle_increment_rad: f64,
    n: usize,
    names: [&str; 2],
) -> std::result::Result<(), Problem> {
    let [min_name, inc_name] = names;
    if angle_increment_rad == 0.0 {
        return Err(Problem::malformed(format!(
            "{inc_name} is 0, expected a non-zero step"
        )));
    }
    if angle_min_rad.abs() > MAX_BEAM_ANGLE_RAD {
        return Err(Problem::malformed(format!(
            "{min_name} is {} rad, expected a direction within one turn (|a| <= 2 pi)",
            show(angle_min_rad)
        )));
    }
    if angle_increment_rad.abs() > MAX_BEAM_ANGLE_RAD {
        return Err(Problem::malformed(format!(
            "{inc_name} is {} rad, more than a turn between beams",
            show(angle_increment_rad)
        )));
    }
    let span = angle_increment_rad * n.saturating_sub(1) as f64;
    let last = angle_min_rad + span;
    if span.abs() > MAX_BEAM_ANGLE_RAD || last.abs() > MAX_BEAM_ANGLE_RAD {
        return Err(Problem::malformed(format!(
            "{n} beams {} rad apart from {} rad span {} rad to {} rad, beyond one turn",
            show(angle_increment_rad),
            show(angle_min_rad),
            show(span),
            show(last)
        )));
    }
    Ok(())
}

/// Parses a range reading (`nan` and `inf` allowed: they are dropped per beam later). A
/// finite reading too large for `f32` becomes `f32::MAX` (at or above any maximum range),
/// not infinity.
pub(crate) fn range(field: &str, i: usize) -> std::result::Result<f32, Problem> {
    let r = field
        .parse::<f32>()
        .map_err(|_| Problem::malformed(format!("range {i} is not a number: {}", quote(field))))?;
    if r.is_infinite() && field.parse::<f64>().is_ok_and(f64::is_finite) {
        return Ok(f32::MAX.copysign(r));
    }
    Ok(r)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;

    #[test]
    fn one_scan_ahead_of_its_neighbours_is_a_glitch_not_the_new_clock() {
        let mut c = ScanClock::default();
        for (k, t) in [10.0, 10.1, 10.2].iter().enumerate() {
            assert_eq!(c.admit(*t, k as u64 + 1).unwrap(), None);
        }
        assert_eq!(c.admit(99_999.0, 4).unwrap(), None); // cannot know yet
        assert!(c.admit(10.3, 5).is_err()); // back, but continues 10.2: one disowns it
        let g = c.admit(10.4, 6).unwrap().expect("two disown it: a glitch");
        assert_eq!((g.line, g.stamp_s, g.before_s), (4, 99_999.0, Some(10.2)));
        assert_eq!((g.resumed_line, g.resumed_s), (6, 10.4));
        assert_eq!(c.admit(10.5, 7).unwrap(), None);
        // A real step back (before the scan before the last) stays a problem, every time.
        let mut c = ScanClock::default();
        for (k, t) in [500.0, 501.0].iter().enumerate() {
            c.admit(*t, k as u64).unwrap();
        }
        for k in 0..5 {
            assert!(c.admit(f64::from(k), 10 + k as u64).is_err());
        }
        // A burst of scans ahead (here three, the middle one even further) is one glitch.
        let mut c = ScanClock::default();
        for (k, t) in [10.0, 10.1, 10.2].iter().enumerate() {
            c.admit(*t, k as u64 + 1).unwrap();
        }
        for (k, t) in [1010.3, 1010.4, 1010.5].iter().enumerate() {
            assert_eq!(c.admit(*t, k as u64 + 4).unwrap(), None);
        }
        assert!(c.admit(10.6, 7).is_err());
        let g = c.admit(10.7, 8).unwrap().expect("a burst of three");
        assert_eq!(
            (g.line, g.stamp_s, g.scans, g.before_s),
            (4, 1010.3, 3, Some(10.2))
        );
        assert_eq!(c.admit(10.8, 9).unwrap(), None);
        // Longer than MAX_GLITCH_BURST, the run ahead is the clock: what follows is behind it.
        let mut c = ScanClock::default();
        c.admit(10.0, 1).unwrap();
        for k in 0..=MAX_GLITCH_BURST as u64 {
            c.admit(1000.0 + k as f64, 2 + k).unwrap();
        }
        for k in 0..5 {
            assert!(c.admit(11.0 + f64::from(k), 100 + k as u64).is_err());
        }
        // A first scan ahead of the rest is a glitch too.
        let mut c = ScanClock::default();
        c.admit(1e6, 1).unwrap();
        assert!(c.admit(3.0, 2).is_err());
        let g = c.admit(4.0, 3).unwrap().expect("a glitch");
        assert_eq!((g.line, g.before_s), (1, None));
        // A jitter of one scan back is skipped and the clock goes on from the later one.
        let mut c = ScanClock::default();
        for (k, t) in [1.0, 2.0, 1.5, 3.0, 4.0].iter().enumerate() {
            let r = c.admit(*t, k as u64);
            assert_eq!(r.is_err(), *t == 1.5, "{t}");
            assert!(r.is_err() || r.unwrap().is_none());
        }
    }

    #[test]
    fn formats_are_recognised_from_content_then_name() {
        let dir = std::env::temp_dir().join(format!("grovemap-sniff-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cases = [
            ("a.txt", "# c\nPARAM x 1\n", Some(LogFormat::Carmen)),
            ("b.dat", "t,x,y,theta\n0,1,2,3\n", Some(LogFormat::ScanCsv)),
            ("c.txt", "1 2 3 4 5 6 7 8\n", Some(LogFormat::Pedestrians)),
            (
                "d.csv",
                "track_id,frame,x_px,y_px,x_m,y_m\n",
                Some(LogFormat::Pedestrians),
            ),
            ("e.log", "", Some(LogFormat::Carmen)),
            ("f.bin", "hello world\n", None),
        ];
        for (name, text, want) in cases {
            let p = dir.join(name);
            std::fs::write(&p, text).unwrap();
            match want {
                Some(f) => assert_eq!(sniff_format(&p).unwrap(), f, "{name}"),
                None => {
                    let msg = sniff_format(&p).unwrap_err().to_string();
                    assert!(
                        msg.contains("f.bin") && msg.contains("hello world"),
                        "{msg}"
                    );
                }
            }
        }
        let missing = sniff_format(&dir.join("missing.log")).unwrap_err();
        assert!(matches!(missing, Error::Io { .. }));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_overlong_line_is_skipped_as_malformed_and_reading_goes_on() {
        let good = "t,x,y,theta,angle_min,angle_increment,range_max,r0\n0,0,0,0,0,0.1,30,5\n";
        let mut text = good.as_bytes().to_vec();
        // A damaged stretch: NUL bytes past the cap, then a line end and one more good scan.
        text.resize(text.len() + MAX_LINE_BYTES + 10, 0);
        text.extend_from_slice(b"\n1,0,0,0,0,0.1,30,6\n");
        let mut log = LogReader::new(
            &text[..],
            "scans.csv".as_ref(),
            LogFormat::ScanCsv,
            LogOptions::default(),
        )
        .unwrap();
        let stamps: Vec<f64> = log
            .by_ref()
            .map(|r| match r.unwrap() {
                LogRecord::Scan(s) => s.stamp_s,
                other => panic!("{other:?}"),
            })
            .collect();
        assert_eq!(stamps, vec![0.0, 1.0]);
        let r = log.report();
        assert_eq!((r.malformed, r.lines), (1, 4));
        assert!(
            r.problems[0].message.contains("longer than any log line"),
            "{:?}",
            r.problems
        );
        assert_eq!(log.bytes_read(), text.len() as u64);
    }

    #[test]
    fn bad_options_are_errors() {
        let bad = [
            LogOptions {
                nominal_period_s: 0.0,
                ..LogOptions::default()
            },
            LogOptions {
                range_max_m: Some(f64::NAN),
                ..LogOptions::default()
            },
            LogOptions {
                frame_rate_hz: Some(-1.0),
                ..LogOptions::default()
            },
        ];
        for o in bad {
            assert!(LogReader::new(&b""[..], "-".as_ref(), LogFormat::Carmen, o).is_err());
        }
    }

    #[test]
    fn problems_beyond_the_cap_are_counted() {
        let text = "FLASER 3\n".repeat(MAX_REPORTED_PROBLEMS + 5);
        let mut r = LogReader::new(
            text.as_bytes(),
            "-".as_ref(),
            LogFormat::Carmen,
            LogOptions::default(),
        )
        .unwrap();
        // No record at all: the iterator ends with the error that says so (issue 3).
        let items: Vec<_> = r.by_ref().collect();
        assert_eq!(items.len(), 1);
        assert!(matches!(items[0], Err(Error::UnusableLog { .. })));
        assert_eq!(r.report().malformed as usize, MAX_REPORTED_PROBLEMS + 5);
        assert_eq!(r.report().problems.len(), MAX_REPORTED_PROBLEMS);
        assert_eq!(r.bytes_read(), text.len() as u64);
    }
}
