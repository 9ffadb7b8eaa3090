//! ROS 2 bags in MCAP (`.mcap`) and in the older sqlite3 storage (`.db3` with
//! `metadata.yaml`): `sensor_msgs/msg/LaserScan` messages become [`LogRecord::Scan`]s, posed
//! from `nav_msgs/msg/Odometry` or `tf2_msgs/msg/TFMessage`. [`BagWriter`] writes such bags
//! (MCAP): scans, odometry, the mount on `/tf_static` and a ground-truth pose.
//!
//! An MCAP bag is streamed with `mcap`'s sans-io linear reader (memory scales with the
//! largest chunk, not the file), read past a message it cannot link to a channel (see
//! [Problems](self#problems)). A sqlite3 bag is read with `rusqlite` (opened read-only; the
//! `db3` feature, on by default), its messages in `(timestamp, id)` order (see
//! [`sqlite`](self#sqlite3-storage)). Both feed the same message handling below, so the same
//! bag in either storage gives the same records. Messages are decoded by the hand-written,
//! bounds-checked CDR decoders of [`decode_laser_scan`], [`decode_odometry`] and
//! [`decode_tf_message`].
//!
//! # Which files
//!
//! The input may be a storage file (`.mcap`, `.db3`), a bag directory, or its
//! `metadata.yaml` (see [`METADATA_FILE`]). A directory's `metadata.yaml` names the storage
//! (`storage_identifier`: `sqlite3` or `mcap`) and the files (`relative_file_paths`, read in
//! turn: a split bag); without one, the directory's `.db3` (or `.mcap`) files are read in the
//! order of their trailing number. Metadata naming another storage or a compressed bag
//! (`compression_mode`) is an [`Error::BagStorage`]; so is a `.db3` file that is not an
//! SQLite database, lacks the `topics` or `messages` table, or whose topics' serialization
//! formats disagree with `metadata.yaml`. A split MCAP bag's files are read in turn too,
//! each its own MCAP file (its channels its own).
//!
//! # sqlite3 storage
//!
//! The `messages` table's ids and timestamps are scanned once (16 bytes per message kept)
//! and sorted by `(timestamp, id)`; each message is then fetched by id. A damaged or
//! truncated file (SQLite's "database disk image is malformed") gives the messages before
//! the damage and one malformed problem naming the file (an error when no scan came before
//! the damage, as for MCAP); a message on a topic id missing
//! from the `topics` table is a malformed problem. [`LogOptions::topic`] must name a topic
//! of the `topics` table (checked before any message is read).
//!
//! # Topics
//!
//! - **Scans**: the topic named by [`LogOptions::topic`], which must be a CDR
//!   `sensor_msgs/msg/LaserScan` channel (otherwise an [`Error::Bag`] naming the topic and its
//!   type); without it, the first such channel in the file. Messages on other topics are
//!   counted by `topic (type)` in [`LogReport::other`].
//! - **Robot poses** (`odom -> base_link`): the first of these two sources to appear, then only
//!   that one: a `nav_msgs/msg/Odometry` topic (its `header.frame_id -> child_frame_id`; the
//!   child is the robot frame), or transforms `odom -> base_link` or `odom -> base_footprint`
//!   (the first seen is the robot frame; also under a namespace, `robot1/odom ->
//!   robot1/base_link`, or with a leading `/`) on a `tf2_msgs/msg/TFMessage` topic (`/tf`). Each
//!   pose is also returned as a [`LogRecord::Odometry`].
//! - **Sensor mount**: the transforms on any TF topic (`/tf_static`, `/tf`), each child to its
//!   parent, chained from a scan's `header.frame_id` up to the robot frame (at most
//!   [`MAX_MOUNT_CHAIN`] links): `base_link -> laser`, or TurtleBot's `base_footprint ->
//!   base_link -> base_scan`. A scan in the robot frame, in `base_link` or `base_footprint`
//!   with no transform between them, or in a frame the chain does not reach, gets the
//!   identity mount; the last are counted by frame in [`LogReport::unmounted_frames`]. The
//!   latest transform of each child is used. A scan whose frame the chain does not reach yet
//!   waits for it (a `/tf_static` recorded after the first scans, a `robot_state_publisher`
//!   started late) while the newest scan is at most [`MAX_MOUNT_WAIT_S`] later (and at most
//!   [`MAX_PENDING_SCANS`] scans wait); after that the frame is taken as unmounted and its
//!   scans go on without waiting, and a chain that arrives later still mounts the scans after
//!   it.
//!
//! A scan's [`ScanRecord::pose`] is the robot pose **interpolated to the scan's stamp**
//! (linear in position, shortest-arc in heading) composed with the mount. A scan waits (at
//! most [`MAX_PENDING_SCANS`] of them) until a pose stamped at or after it has been read; a
//! scan that cannot be bracketed (before the first pose, after the last at the end of the
//! bag) takes the nearest pose within [`MAX_POSE_EXTRAPOLATION_S`], or none.
//!
//! # Problems
//!
//! [`ScanRecord::line`] and [`LogProblem::line`](crate::LogProblem) are the 1-based index of
//! the message in the bag. A message that does not decode (truncated, a representation id
//! that is not CDR, bytes of another type) is a [`ProblemKind::Malformed`] problem whose text
//! names the topic and the 1-based index of the message on that topic; a scan stamped before
//! the previous one is [`ProblemKind::TimeBackwards`], except that a single scan whose stamp
//! ran ahead of the scans around it (or a burst of a few) is taken as a clock glitch, as in
//! the other logs (see
//! [`ClockGlitch`](crate::ClockGlitch)): it is returned restamped between its neighbours
//! ([`ClockGlitch::estimated_stamp`](crate::ClockGlitch::estimated_stamp)) but **without a
//! pose**, since the robot pose at a wrong stamp is unknown (a mapper then takes the latest
//! pose it knows), and the scans after it go on. An MCAP message on a channel the bag never
//! defined, or whose definition was refused (it names an undefined schema) or contradicted
//! (the same id defined again differently), is a malformed problem, and the messages after it
//! are read. A bag that ends early (a truncated
//! file) is one malformed problem after the last message that could be read, or an
//! [`Error::BagStorage`] when no scan topic came before the damage (nothing of it is usable: the
//! map file must not be written).

mod bagdir;
mod cdr;
mod encode;
mod mcap_messages;
#[cfg(feature = "db3")]
mod sqlite;
mod writer;

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use grovemap::{Pose2, wrap_angle};

pub use bagdir::METADATA_FILE;
pub(crate) use bagdir::{BagFiles, Storage, resolve};
pub use cdr::{
    CdrError, CdrReader, LaserScanMsg, StampedPose, decode_laser_scan, decode_odometry,
    decode_tf_message, yaw_of_quaternion,
};
pub use encode::{
    CdrWriter, POSE_STAMPED_TYPE, PlanarCovariance, encode_laser_scan, encode_odometry,
    encode_odometry_with_covariance, encode_pose_stamped, encode_tf_message, schema_text,
    split_stamp,
};
pub use writer::{BagTopics, BagWriter, MAP_FRAME};

use super::{
    BeamLayout, LogOptions, LogRecord, LogReport, OdomRecord, Problem, ProblemKind, ScanClock,
    ScanRecord, check_beams, push_glitch,
};
use crate::error::{Error, Result};
use mcap_messages::McapItem;

/// The first bytes of an MCAP file.
pub const MCAP_MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
/// The first bytes of an SQLite database (a `.db3` file).
pub const SQLITE_MAGIC: &[u8; 16] = b"SQLite format 3\0";

/// The two tables of rosbag2's `sqlite3` storage as its plugin creates them (the columns the
/// `.db3` reader uses), for writing bags in tests, benches and fuzz targets.
pub const DB3_SCHEMA: &str = "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL,
  type TEXT NOT NULL, serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
  timestamp INTEGER NOT NULL, data BLOB NOT NULL);";

/// The schema name of the scans read.
pub const LASER_SCAN_TYPE: &str = "sensor_msgs/msg/LaserScan";
/// The schema name of odometry messages.
pub const ODOMETRY_TYPE: &str = "nav_msgs/msg/Odometry";
/// The schema name of TF messages.
pub const TF_TYPE: &str = "tf2_msgs/msg/TFMessage";
/// The frame robot poses are given in when they come from TF.
pub const ODOM_FRAME: &str = "odom";
/// The robot's body frame: TF poses are `odom -> base_link`, mounts `base_link -> sensor`.
pub const BASE_FRAME: &str = "base_link";
/// The other common robot frame (REP 120's footprint, TurtleBot's odometry child): TF poses
/// `odom -> base_footprint` are taken too, and a sensor's mount is found along the static
/// transforms from it (`base_footprint -> base_link -> laser`).
pub const FOOTPRINT_FRAME: &str = "base_footprint";
/// The longest chain of transforms from the robot frame to a sensor frame followed.
pub const MAX_MOUNT_CHAIN: usize = 16;

/// Whether the topic name `wanted` (as given, `--topic`) names the bag's topic `topic`: the
/// same name, or a relative name resolved in the root namespace as ROS does (`scan` is
/// `/scan`).
pub(crate) fn names_topic(wanted: &str, topic: &str) -> bool {
    wanted == topic || (!wanted.starts_with('/') && topic.strip_prefix('/') == Some(wanted))
}

/// Whether a TF transform `parent -> child` is the robot's odometry: `odom -> base_link` or
/// `odom -> base_footprint`, also under a common namespace (`robot1/odom ->
/// robot1/base_link`) or with ROS 1's leading slash (`/odom -> /base_link`).
fn is_odometry_transform(parent: &str, child: &str) -> bool {
    let split = |f: &str| {
        let f = f.strip_prefix('/').unwrap_or(f);
        match f.rfind('/') {
            Some(i) => (f[..=i].to_owned(), f[i + 1..].to_owned()),
            None => (String::new(), f.to_owned()),
        }
    };
    let ((pn, p), (cn, c)) = (split(parent), split(child));
    pn == cn && p == ODOM_FRAME && (c == BASE_FRAME || c == FOOTPRINT_FRAME)
}

/// The largest MCAP record (a chunk, a message) read, bytes: a corrupt length field cannot
/// make the reader allocate more (found by the fuzz smoke test: a flipped chunk length asked
/// for exabytes).
pub const MAX_BAG_RECORD_BYTES: usize = 256 << 20;

/// How many scans may wait for a later pose before the oldest is released without one.
pub const MAX_PENDING_SCANS: usize = 256;
/// How far (seconds) from the nearest pose a scan that cannot be bracketed may be.
pub const MAX_POSE_EXTRAPOLATION_S: f64 = 0.5;
/// How long (seconds of the scans' clock) a scan whose frame has no chain of transforms up
/// to the robot frame yet waits for one (a late `/tf_static`) before its frame is taken as
/// unmounted.
pub const MAX_MOUNT_WAIT_S: f64 = 10.0;

/// Counts the bytes read through it (for progress bars).
struct Counting<R> {
    inner: R,
    count: Arc<AtomicU64>,
}

impl<R: Read> Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.count.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }
}

/// Where robot poses come from: the first source seen.
#[derive(Debug, Clone, PartialEq)]
enum PoseSource {
    Undecided,
    Odometry(String),
    Tf,
}

/// What one step of a [`BagStream`] produced.
#[derive(Debug)]
pub(crate) enum Step {
    /// A record, from the message with this 1-based index.
    Record(LogRecord),
    /// A recoverable problem at the message with this 1-based index.
    Problem(u64, Problem),
    /// The end of the bag.
    End,
}

/// A scan waiting for its pose.
#[derive(Debug)]
struct Pending {
    scan: ScanRecord,
    frame_id: String,
    /// Its stamp ran ahead of the scans around it (a clock glitch): released without a pose.
    glitched: bool,
}

/// Opens one file of a split MCAP bag.
pub(crate) type SplitOpener<R> = fn(&Path) -> std::io::Result<R>;

/// Where a bag's messages come from.
enum Source<R> {
    Mcap {
        messages: mcap_messages::McapMessages<Counting<R>>,
        bytes: Arc<AtomicU64>,
        /// A split bag: its files still to read, and how to open one.
        next_files: Option<(VecDeque<PathBuf>, SplitOpener<R>)>,
    },
    #[cfg(feature = "db3")]
    Db3(sqlite::Db3Messages),
}

/// One message of either storage.
struct BagMessage<'a> {
    topic: &'a str,
    type_name: &'a str,
    /// The serialization format (MCAP `message_encoding`, `.db3` `serialization_format`).
    encoding: &'a str,
    data: &'a [u8],
    log_time_ns: u64,
}

/// The bag side of a [`crate::LogReader`].
pub(crate) struct BagStream<R> {
    input: Source<R>,
    path: PathBuf,
    wanted_topic: Option<String>,
    /// [`LogOptions::tf_odometry`].
    tf_odometry: Option<(String, String)>,
    scan_topic: Option<String>,
    /// Per topic: its type, its serialization format and the messages seen.
    topics: BTreeMap<String, (String, String, u64)>,
    source: PoseSource,
    poses: VecDeque<(f64, Pose2)>,
    /// The frame robot poses are of: the odometry's child frame, or the `odom ->` child of
    /// the TF poses (`base_link` until one is seen).
    robot_frame: String,
    /// Every other transform seen on a TF topic: child frame -> (parent frame, pose).
    transforms: BTreeMap<String, (String, Pose2, bool)>,
    /// Frames whose scans waited [`MAX_MOUNT_WAIT_S`] for a mount and did not get one: their
    /// scans no longer wait.
    unmountable: BTreeSet<String>,
    pending: VecDeque<Pending>,
    ready: VecDeque<Step>,
    index: u64,
    /// The scans' clock: the order of their stamps, and its glitches.
    clock: ScanClock,
    ended: bool,
}

impl<R> std::fmt::Debug for BagStream<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BagStream")
            .field("path", &self.path)
            .field("scan_topic", &self.scan_topic)
            .field("index", &self.index)
            .finish_non_exhaustive()
    }
}

impl<R> BagStream<R> {
    /// Bytes read from the file so far (for a `.db3` bag, estimated from the messages read).
    pub(crate) fn bytes_read(&self) -> u64 {
        match &self.input {
            Source::Mcap { bytes, .. } => bytes.load(Ordering::Relaxed),
            #[cfg(feature = "db3")]
            Source::Db3(d) => d.bytes_read(),
        }
    }

    /// Messages read so far.
    pub(crate) fn messages_read(&self) -> u64 {
        self.index
    }
}

/// The messages of one MCAP file read through `reader`, its bytes counted into `bytes`.
fn mcap_messages<R: Read>(
    reader: R,
    bytes: &Arc<AtomicU64>,
) -> mcap_messages::McapMessages<Counting<R>> {
    mcap_messages::McapMessages::new(
        Counting {
            inner: reader,
            count: Arc::clone(bytes),
        },
        mcap::sans_io::LinearReaderOptions::default()
            .with_record_length_limit(MAX_BAG_RECORD_BYTES)
            .with_prevalidate_chunk_crcs(true),
    )
}

impl<R: Read> BagStream<R> {
    /// A stream over the MCAP bytes of `reader`.
    pub(crate) fn new(reader: R, path: &Path, options: &LogOptions) -> Self {
        Self::with_mcap(reader, None, path, options)
    }

    /// A stream over a split MCAP bag: `first`, then each of `rest` opened with `open` in
    /// turn (each file its own MCAP, its channels its own).
    pub(crate) fn split(
        first: R,
        rest: Vec<PathBuf>,
        open: SplitOpener<R>,
        path: &Path,
        options: &LogOptions,
    ) -> Self {
        Self::with_mcap(first, Some((rest.into(), open)), path, options)
    }

    fn with_mcap(
        first: R,
        next_files: Option<(VecDeque<PathBuf>, SplitOpener<R>)>,
        path: &Path,
        options: &LogOptions,
    ) -> Self {
        let bytes = Arc::new(AtomicU64::new(0));
        let source = Source::Mcap {
            messages: mcap_messages(first, &bytes),
            bytes,
            next_files,
        };
        Self::with_source(source, path, options)
    }
}

impl<R> BagStream<R> {
    /// A stream over the `.db3` files of a sqlite3 bag; `path` is the input as given.
    ///
    /// Errors: see [`sqlite::Db3Messages::open`].
    #[cfg(feature = "db3")]
    pub(crate) fn open_db3(bag: BagFiles, path: &Path, options: &LogOptions) -> Result<Self> {
        let messages = sqlite::Db3Messages::open(bag.files, bag.metadata, options.topic.clone())?;
        Ok(Self::with_source(Source::Db3(messages), path, options))
    }

    fn with_source(source: Source<R>, path: &Path, options: &LogOptions) -> Self {
        Self {
            input: source,
            path: path.to_path_buf(),
            wanted_topic: options.topic.clone(),
            tf_odometry: options.tf_odometry.clone(),
            scan_topic: None,
            topics: BTreeMap::new(),
            source: PoseSource::Undecided,
            poses: VecDeque::new(),
            robot_frame: BASE_FRAME.to_owned(),
            transforms: BTreeMap::new(),
            unmountable: BTreeSet::new(),
            pending: VecDeque::new(),
            ready: VecDeque::new(),
            index: 0,
            clock: ScanClock::default(),
            ended: false,
        }
    }
}

impl<R: Read> BagStream<R> {
    /// The next record, problem or the end.
    ///
    /// Errors: the chosen topic is not a CDR LaserScan channel or is not in the bag; the bag
    /// has no LaserScan channel.
    pub(crate) fn step(&mut self, report: &mut LogReport) -> Result<Step> {
        loop {
            if let Some(s) = self.ready.pop_front() {
                return Ok(s);
            }
            if self.ended {
                if self.pending.is_empty() {
                    return Ok(Step::End);
                }
                self.release(true, report);
                continue;
            }
            match &mut self.input {
                Source::Mcap {
                    messages,
                    bytes,
                    next_files,
                } => match messages.next_item() {
                    None => match next_files
                        .as_mut()
                        .and_then(|(files, open)| Some((files.pop_front()?, *open)))
                    {
                        Some((file, open)) => {
                            let reader = open(&file).map_err(|source| Error::Io {
                                action: "opening",
                                source,
                                path: file.clone(),
                            })?;
                            *messages = mcap_messages(reader, bytes);
                        }
                        None => self.end()?,
                    },
                    Some(McapItem::Damaged(e)) => self.damaged(&e)?,
                    Some(McapItem::Skipped(why)) => {
                        self.index += 1;
                        let p = Problem::malformed(format!("{why}: skipped"));
                        self.ready.push_back(Step::Problem(self.index, p));
                    }
                    Some(McapItem::Message(m)) => {
                        let type_name = m
                            .channel
                            .schema
                            .as_ref()
                            .map_or("(no schema)", |s| s.name.as_str());
                        self.index += 1;
                        self.message(
                            &BagMessage {
                                topic: &m.channel.topic,
                                type_name,
                                encoding: &m.channel.message_encoding,
                                data: &m.data,
                                log_time_ns: m.log_time,
                            },
                            report,
                        )?;
                    }
                },
                #[cfg(feature = "db3")]
                Source::Db3(db) => match db.step()? {
                    sqlite::Db3Step::End => self.end()?,
                    sqlite::Db3Step::Problem {
                        message,
                        is_message,
                    } => {
                        if is_message {
                            self.index += 1;
                            let p = Problem::malformed(message);
                            self.ready.push_back(Step::Problem(self.index, p));
                        } else {
                            self.damaged(&message)?;
                        }
                    }
                    sqlite::Db3Step::Message {
                        topic,
                        log_time_ns,
                        data,
                    } => {
                        self.index += 1;
                        self.message(
                            &BagMessage {
                                topic: &topic.name,
                                type_name: &topic.type_name,
                                encoding: &topic.serialization_format,
                                data: &data,
                                log_time_ns,
                            },
                            report,
                        )?;
                    }
                },
            }
        }
    }
}

impl<R> BagStream<R> {
    /// The end of the bag's messages.
    fn end(&mut self) -> Result<()> {
        self.ended = true;
        self.check_topic_found()
    }

    /// Damage after the last readable message: the end of the readable bag, a recoverable
    /// problem when scans were found before it.
    ///
    /// Errors: no scan topic was found before the damage (nothing of the bag is usable: a
    /// file that is not a bag at all, or one damaged from the start).
    fn damaged(&mut self, what: &str) -> Result<()> {
        self.ended = true;
        let text = format!(
            "the bag ends early or is damaged after message {}: {what}",
            self.index
        );
        if self.scan_topic.is_none() {
            return Err(Error::BagStorage {
                message: format!("{text}; no {LASER_SCAN_TYPE} topic before that"),
                path: self.path.clone(),
            });
        }
        self.ready
            .push_back(Step::Problem(self.index, Problem::malformed(text)));
        Ok(())
    }

    fn check_topic_found(&self) -> Result<()> {
        if self.scan_topic.is_some() {
            return Ok(());
        }
        let seen: Vec<String> = self
            .topics
            .iter()
            .map(|(t, (ty, enc, _))| {
                if enc == "cdr" {
                    format!("{t} ({ty})")
                } else {
                    format!("{t} ({ty}, serialization format {enc:?})")
                }
            })
            .collect();
        let seen = if seen.is_empty() {
            "none".to_owned()
        } else {
            seen.join(", ")
        };
        let message = match &self.wanted_topic {
            Some(t) => format!("no messages on topic {t}; topics in the bag: {seen}"),
            None => {
                format!("no {LASER_SCAN_TYPE} topic with CDR encoding; topics in the bag: {seen}")
            }
        };
        Err(Error::Bag {
            topic: self
                .wanted_topic
                .clone()
                .unwrap_or_else(|| "(any)".to_owned()),
            message,
            path: self.path.clone(),
        })
    }

    /// Handles one message.
    fn message(&mut self, m: &BagMessage<'_>, report: &mut LogReport) -> Result<()> {
        self.handle(m, report)?;
        self.release(self.pending.len() > MAX_PENDING_SCANS, report);
        Ok(())
    }

    fn handle(&mut self, m: &BagMessage<'_>, report: &mut LogReport) -> Result<()> {
        let (topic, type_name) = (m.topic, m.type_name);
        let is_cdr = m.encoding == "cdr";
        let on_topic = match self.topics.get_mut(topic) {
            Some((_, _, n)) => {
                *n += 1;
                *n
            }
            None => {
                self.topics.insert(
                    topic.to_owned(),
                    (type_name.to_owned(), m.encoding.to_owned(), 1),
                );
                1
            }
        };
        let index = self.index;
        let bad = |e: CdrError| {
            Step::Problem(
                index,
                Problem::malformed(format!("topic {topic}, message {on_topic}: {e}")),
            )
        };
        if self.scan_topic.is_none() {
            let chosen = match &self.wanted_topic {
                Some(t) if names_topic(t, topic) => {
                    if type_name != LASER_SCAN_TYPE || !is_cdr {
                        return Err(Error::Bag {
                            topic: topic.to_owned(),
                            message: format!(
                                "the topic is {type_name} in {:?} encoding, expected {LASER_SCAN_TYPE} in CDR",
                                m.encoding
                            ),
                            path: self.path.clone(),
                        });
                    }
                    true
                }
                Some(_) => false,
                None => type_name == LASER_SCAN_TYPE && is_cdr,
            };
            if chosen {
                self.scan_topic = Some(topic.to_owned());
                report.scan_topic = Some(topic.to_owned());
            }
        }
        if self.scan_topic.as_deref() == Some(topic) {
            match decode_laser_scan(m.data) {
                Ok(s) => self.scan(s, m.log_time_ns, report),
                Err(e) => self.ready.push_back(bad(e)),
            }
            return Ok(());
        }
        if is_cdr && type_name == ODOMETRY_TYPE {
            // A transform named in the options is the pose source asked for: odometry topics
            // are then other messages, not a silent override of the request.
            if self.source == PoseSource::Undecided && self.tf_odometry.is_none() {
                self.source = PoseSource::Odometry(topic.to_owned());
            }
            if self.source == PoseSource::Odometry(topic.to_owned()) {
                match decode_odometry(m.data) {
                    Ok(p) => {
                        if report.pose_source.is_none() {
                            report.pose_source = Some(format!(
                                "{topic} ({ODOMETRY_TYPE}, {} -> {})",
                                p.parent, p.child
                            ));
                        }
                        if !p.child.is_empty() {
                            self.robot_frame = p.child;
                        }
                        self.pose(p.stamp_s, Pose2::new(p.x_m, p.y_m, p.yaw_rad));
                    }
                    Err(e) => self.ready.push_back(bad(e)),
                }
                return Ok(());
            }
        }
        if is_cdr && type_name == TF_TYPE {
            match decode_tf_message(m.data) {
                Ok(transforms) => {
                    for t in transforms {
                        let pose = Pose2::new(t.x_m, t.y_m, t.yaw_rad);
                        if !pose.is_finite() {
                            // A NaN mount would make every scan's pose NaN, far from here.
                            let p = Problem::new(
                                ProblemKind::NonFinite,
                                format!(
                                    "topic {topic}, message {on_topic}: the transform {} -> {} is not finite ({pose:?})",
                                    t.parent, t.child
                                ),
                            );
                            self.ready.push_back(Step::Problem(index, p));
                            continue;
                        }
                        let seen = &mut report.transforms;
                        if seen.len() < crate::log::MAX_REPORTED_TRANSFORMS
                            || seen.contains_key(&t.child)
                        {
                            seen.insert(t.child.clone(), t.parent.clone());
                        }
                        let odometry = match &self.tf_odometry {
                            Some((p, c)) => t.parent == *p && t.child == *c,
                            None => is_odometry_transform(&t.parent, &t.child),
                        };
                        if odometry {
                            if self.source == PoseSource::Undecided {
                                self.source = PoseSource::Tf;
                                self.robot_frame.clone_from(&t.child);
                                report.pose_source =
                                    Some(format!("{topic} {} -> {}", t.parent, t.child));
                            }
                            if self.source == PoseSource::Tf && t.child == self.robot_frame {
                                self.pose(t.stamp_s, pose);
                                continue;
                            }
                        }
                        if t.parent != t.child {
                            self.transforms.insert(t.child, (t.parent, pose, t.flipped));
                        }
                    }
                }
                Err(e) => self.ready.push_back(bad(e)),
            }
            return Ok(());
        }
        *report
            .other
            .entry(format!("{topic} ({type_name})"))
            .or_default() += 1;
        Ok(())
    }

    /// Queues a decoded scan until its pose is known, or refuses it as out of the clock's
    /// order.
    fn scan(&mut self, s: LaserScanMsg, log_time_ns: u64, report: &mut LogReport) {
        // A driver that leaves the stamp at 0 gets the time the message was logged.
        let stamp_s = if s.stamp_s == 0.0 {
            log_time_ns as f64 * 1e-9
        } else {
            s.stamp_s
        };
        // The beam layout as a text log's is checked (before the clock sees the scan): a
        // layout beyond a turn is a bad message, not a scan to map.
        if let Err(p) = check_beams(
            f64::from(s.angle_min_rad),
            f64::from(s.angle_increment_rad),
            s.ranges_m.len(),
            ["angle_min", "angle_increment"],
        ) {
            self.ready.push_back(Step::Problem(self.index, p));
            return;
        }
        match self.clock.admit(stamp_s, self.index) {
            Err(p) => {
                self.ready.push_back(Step::Problem(self.index, p));
                return;
            }
            Ok(Some(glitch)) => {
                // The glitched scans (from glitch.line on, up to this one) are still waiting
                // for a pose at their (wrong) stamps: they go without one, restamped between
                // their neighbours.
                for g in self
                    .pending
                    .iter_mut()
                    .filter(|p| p.scan.line >= glitch.line)
                {
                    g.glitched = true;
                    g.scan.stamp_s = glitch.estimated_stamp(g.scan.line);
                }
                push_glitch(report, glitch);
            }
            Ok(None) => {}
        }
        self.pending.push_back(Pending {
            scan: ScanRecord {
                line: self.index,
                stamp_s,
                ranges_m: s.ranges_m,
                layout: BeamLayout::Uniform {
                    angle_min_rad: f64::from(s.angle_min_rad),
                    angle_increment_rad: f64::from(s.angle_increment_rad),
                },
                range_min_m: f64::from(s.range_min_m),
                range_max_m: f64::from(s.range_max_m),
                pose: None,
            },
            frame_id: s.frame_id,
            glitched: false,
        });
    }

    /// Records a robot pose and returns it as an odometry record.
    fn pose(&mut self, stamp_s: f64, pose: Pose2) {
        let line = self.index;
        if !pose.is_finite() {
            let p = Problem::new(
                ProblemKind::NonFinite,
                format!("the robot pose at {stamp_s} s is not finite: {pose:?}"),
            );
            self.ready.push_back(Step::Problem(line, p));
            return;
        }
        if self.poses.back().is_some_and(|&(t, _)| stamp_s < t) {
            let p = Problem::new(
                ProblemKind::TimeBackwards,
                format!("the robot pose at {stamp_s} s is earlier than the previous one"),
            );
            self.ready.push_back(Step::Problem(line, p));
            return;
        }
        self.poses.push_back((stamp_s, pose));
        self.ready
            .push_back(Step::Record(LogRecord::Odometry(OdomRecord {
                line,
                stamp_s,
                pose,
            })));
    }

    /// The pose of `frame` in the robot frame, along the transforms seen (each child to its
    /// parent, at most [`MAX_MOUNT_CHAIN`] of them), and whether the frame is upside down in
    /// it (an odd number of flipped links, [`StampedPose::flipped`]: its angles mirrored);
    /// `None` when the chain does not reach the robot frame. A scan in `base_link` when the
    /// robot frame is `base_footprint` (or the other way round) without a transform between
    /// them is taken as mounted at the origin.
    ///
    /// A flipped link `t` maps a child pose `q` to `t (x_q, -y_q, -theta_q)`: the child's y
    /// axis (and so its turning sense) is reversed in the parent.
    fn mount(&self, frame: &str) -> Option<(Pose2, bool)> {
        let mut pose = Pose2::identity();
        let mut flipped = false;
        let mut at = frame;
        for _ in 0..=MAX_MOUNT_CHAIN {
            if at == self.robot_frame {
                return Some((pose, flipped));
            }
            match self.transforms.get(at) {
                Some((parent, t, flip)) => {
                    let inner = if *flip {
                        Pose2::new(pose.x_m, -pose.y_m, -pose.theta_rad)
                    } else {
                        pose
                    };
                    pose = t.compose(&inner);
                    flipped ^= *flip;
                    at = parent;
                }
                None => {
                    let bases = [BASE_FRAME, FOOTPRINT_FRAME];
                    return (bases.contains(&at) && bases.contains(&self.robot_frame.as_str()))
                        .then_some((pose, flipped));
                }
            }
        }
        None
    }

    /// Releases the scans whose pose is known (or every waiting one with `force`, one at a
    /// time when only over the cap).
    fn release(&mut self, force: bool, report: &mut LogReport) {
        let mut forced = force;
        while let Some(front) = self.pending.front() {
            let t = front.scan.stamp_s;
            let bracketed = self.poses.back().is_some_and(|&(last, _)| last >= t);
            if !bracketed && !forced && !front.glitched {
                break;
            }
            let mount = self.mount(&front.frame_id);
            if mount.is_none() && !front.glitched && !self.unmountable.contains(&front.frame_id) {
                // Its frame has no mount yet: wait for one (a late /tf_static), for a while.
                let newest = self.pending.back().map_or(t, |p| p.scan.stamp_s);
                if !forced && newest - t <= MAX_MOUNT_WAIT_S {
                    break;
                }
                if !self.ended {
                    self.unmountable.insert(front.frame_id.clone());
                }
            }
            let Some(Pending {
                mut scan,
                frame_id,
                glitched,
            }) = self.pending.pop_front()
            else {
                break;
            };
            if !self.ended {
                forced = false;
            }
            let (mount, flipped) = mount.unwrap_or_else(|| {
                *report.unmounted_frames.entry(frame_id.clone()).or_default() += 1;
                (Pose2::identity(), false)
            });
            // An upside-down scanner sweeps the other way: its beam angles mirrored.
            if flipped
                && let BeamLayout::Uniform {
                    angle_min_rad,
                    angle_increment_rad,
                } = &mut scan.layout
            {
                *angle_min_rad = -*angle_min_rad;
                *angle_increment_rad = -*angle_increment_rad;
            }
            scan.pose = if glitched {
                None
            } else {
                self.robot_pose_at(t)
                    .map(|robot| robot.compose(&mount).wrapped())
            };
            self.ready.push_back(Step::Record(LogRecord::Scan(scan)));
            if glitched {
                continue;
            }
            // Poses older than the one at or before this scan are no longer needed: the scans
            // the clock admits after it are stamped at or after it (not the next waiting scan's
            // stamp, which may be a glitch far ahead).
            while self.poses.len() >= 2 && self.poses[1].0 <= t {
                self.poses.pop_front();
            }
        }
    }

    /// The robot pose at `t_s`: interpolated between the poses around it, or the nearest
    /// within [`MAX_POSE_EXTRAPOLATION_S`].
    fn robot_pose_at(&self, t_s: f64) -> Option<Pose2> {
        let after = self.poses.iter().position(|&(t, _)| t >= t_s);
        let near =
            |(t, p): (f64, Pose2)| ((t - t_s).abs() <= MAX_POSE_EXTRAPOLATION_S).then_some(p);
        match after {
            Some(0) => self.poses.front().copied().and_then(near),
            Some(i) => {
                let (t0, a) = self.poses[i - 1];
                let (t1, b) = self.poses[i];
                Some(interpolate(a, b, (t_s - t0) / (t1 - t0)))
            }
            None => self.poses.back().copied().and_then(near),
        }
    }
}

/// The pose a fraction `f` of the way from `a` to `b`: linear in position, along the shorter
/// arc in heading.
pub fn interpolate(a: Pose2, b: Pose2, f: f64) -> Pose2 {
    let f = if f.is_finite() {
        f.clamp(0.0, 1.0)
    } else {
        0.0
    };
    Pose2::new(
        a.x_m + f * (b.x_m - a.x_m),
        a.y_m + f * (b.y_m - a.y_m),
        wrap_angle(a.theta_rad + f * wrap_angle(b.theta_rad - a.theta_rad)),
    )
}

#[cfg(test)]
mod tests {
    use super::is_odometry_transform;

    #[test]
    fn odometry_transforms_are_recognised_under_namespaces() {
        for (parent, child) in [
            ("odom", "base_link"),
            ("odom", "base_footprint"),
            ("/odom", "/base_link"),
            ("robot1/odom", "robot1/base_link"),
            ("/robot1/odom", "/robot1/base_footprint"),
        ] {
            assert!(is_odometry_transform(parent, child), "{parent} -> {child}");
        }
        for (parent, child) in [
            ("map", "odom"),
            ("odom", "laser"),
            ("robot1/odom", "robot2/base_link"),
            ("odom", "robot1/base_link"),
            ("base_link", "base_footprint"),
        ] {
            assert!(!is_odometry_transform(parent, child), "{parent} -> {child}");
        }
    }
}
