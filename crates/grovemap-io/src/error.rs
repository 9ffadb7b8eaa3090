//! The error type of the I/O crate.

use std::path::PathBuf;

/// Everything that can go wrong reading or writing grovemap files.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The operating system refused a read or write. Its message is the [`std::error::Error::source`],
    /// not repeated in this error's own text (print the chain, e.g. with anyhow's `{:#}`).
    #[error("{action} {path}")]
    Io {
        /// What was being done (`"reading"`, `"writing"`, ...).
        action: &'static str,
        /// The error from the operating system.
        source: std::io::Error,
        /// The file.
        path: PathBuf,
    },
    /// A line of a CSV file could not be understood.
    #[error("{path}:{line}: {message}")]
    Csv {
        /// 1-based line number.
        line: usize,
        /// What is wrong with it.
        message: String,
        /// The file (`-` for text not read from a file).
        path: PathBuf,
    },
    /// A record (line) of a dataset file could not be understood, or breaks an ordering the
    /// format promises (for example time stamps that go backwards).
    #[error("{path}:{line}: {message}")]
    Record {
        /// 1-based line number.
        line: usize,
        /// What is wrong with it.
        message: String,
        /// The file.
        path: PathBuf,
    },
    /// A line of a robot log (CARMEN, scans CSV, pedestrian trajectories) could not be
    /// understood, in strict mode (otherwise such lines are counted and skipped, see
    /// [`crate::LogReport`]).
    #[error("{path}:{line}: {message}")]
    Log {
        /// 1-based line number.
        line: u64,
        /// What is wrong with it.
        message: String,
        /// The file (`-` for text not read from a file).
        path: PathBuf,
    },
    /// A ROS 2 bag cannot be read as asked: the chosen topic is not a CDR
    /// `sensor_msgs/msg/LaserScan` channel, is not in the bag, or the bag has no scans.
    #[error("{path}: topic {topic}: {message}")]
    Bag {
        /// The topic (empty when no topic was chosen).
        topic: String,
        /// What is wrong.
        message: String,
        /// The bag file.
        path: PathBuf,
    },
    /// A ROS 2 bag's storage cannot be read: a `.db3` file that is not an SQLite database,
    /// lacks rosbag2's `topics` or `messages` table, or cannot be read (SQLite's message, e.g.
    /// "database disk image is malformed"); a `metadata.yaml` that names another storage, a
    /// compressed bag, missing files, or serialization formats its storage contradicts.
    #[error("{path}: {message}")]
    BagStorage {
        /// What is wrong.
        message: String,
        /// The storage file, metadata file or bag directory.
        path: PathBuf,
    },
    /// A log was read to its end but gave nothing usable: no scan or person record at all, a
    /// CARMEN file without any CARMEN message, or mostly lines that could not be read (see
    /// [`crate::LogReader`]). A caller that writes an output from the log stops before it.
    #[error("{path}: {message}")]
    UnusableLog {
        /// What was found, and what to try.
        message: String,
        /// The file.
        path: PathBuf,
    },
    /// The format of a log file could not be recognised from its name or its first lines.
    #[error("{path}: {message}")]
    UnknownLogFormat {
        /// What was seen.
        message: String,
        /// The file.
        path: PathBuf,
    },
    /// A grove file could not be understood.
    #[error("{path}: {message}")]
    Grove {
        /// What is wrong.
        message: String,
        /// The file.
        path: PathBuf,
    },
    /// A value cannot be drawn or written (for example an empty grid).
    #[error("{what}: {message}")]
    Invalid {
        /// What was being written.
        what: &'static str,
        /// What is wrong.
        message: String,
    },
    /// Drawing a figure failed (plotters reported an error, e.g. a font without a glyph).
    #[error("drawing the figure: {message}")]
    Draw {
        /// The drawing library's message.
        message: String,
    },
    /// The PNG encoder failed.
    #[error("encoding PNG {path}: {message}")]
    Png {
        /// The encoder's message.
        message: String,
        /// The file.
        path: PathBuf,
    },
    /// A file given as a map file is not one: it does not start with [`crate::MAP_MAGIC`].
    #[error("{path}: not a grovemap map file (it does not start with \"GROVEMAP\")")]
    NotAMapFile {
        /// The file.
        path: PathBuf,
    },
    /// A map file was written in a newer format than this build reads.
    #[error(
        "{path}: written by a newer grovemap: version {version}, this build reads up to {supported}"
    )]
    NewerMapFormat {
        /// The file's format version.
        version: u32,
        /// The newest version this build reads ([`crate::MAP_FORMAT_VERSION`]).
        supported: u32,
        /// The file.
        path: PathBuf,
    },
    /// A map file is shorter than its header says (an interrupted copy, a full disk).
    #[error("{path}: truncated map file: expected at least {expected} bytes, found {found}")]
    TruncatedMap {
        /// Bytes the file needs.
        expected: u64,
        /// Bytes it has.
        found: u64,
        /// The file.
        path: PathBuf,
    },
    /// A map file's checksum does not match its contents: it was damaged after it was written.
    #[error(
        "{path}: corrupted map file: its CRC-32 is {computed:#010x} but the file records {stored:#010x}"
    )]
    MapChecksum {
        /// The checksum recorded in the file.
        stored: u32,
        /// The checksum of the file's contents.
        computed: u32,
        /// The file.
        path: PathBuf,
    },
    /// A map file's checksum matches but its contents are inconsistent (a value out of range,
    /// counts that contradict each other).
    #[error("{path}: invalid map file: {message}")]
    InvalidMap {
        /// What is wrong, naming the field.
        message: String,
        /// The file.
        path: PathBuf,
    },
    /// A map file names a forgetting policy this build does not know (written by a newer
    /// grovemap).
    #[error(
        "{path}: policy at offset 24 is {id}, which this build does not know (0 equal probability, 1 naive recursive, 2 half-life): the file needs a newer grovemap"
    )]
    UnknownMapPolicy {
        /// The policy id found.
        id: u8,
        /// The file.
        path: PathBuf,
    },
    /// A `.npy` file cannot be read as `f64` in C order (another dtype, a bad header, data
    /// that do not match the shape), or values do not match the shape to write.
    #[error("{path}: {message}")]
    Npy {
        /// What is wrong.
        message: String,
        /// The file.
        path: PathBuf,
    },
    /// A map file holds a required section this build does not know.
    #[error("{path}: the map file has a section {tag:?} that needs a newer grovemap")]
    UnknownMapSection {
        /// The section's 4-byte tag.
        tag: String,
        /// The file.
        path: PathBuf,
    },
    /// An error of the core library (a bad parameter, a non-finite value), passed on as it is,
    /// so that code returning this crate's [`Result`] can use `?` on the core's calls.
    #[error(transparent)]
    Core(#[from] grovemap::Error),
    /// An output path names the same file as an input (the same path, or a link to it):
    /// writing it would destroy the input.
    #[error("{path}: this output is the input {input}; writing it would destroy the input")]
    OutputIsInput {
        /// The input it would overwrite.
        input: PathBuf,
        /// The output path as given.
        path: PathBuf,
    },
}

/// Shorthand for results of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;
