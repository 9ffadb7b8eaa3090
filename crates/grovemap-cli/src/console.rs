//! Console output that never panics and never stops a command.
//!
//! `println!` panics when standard output cannot be written (a pipe whose reader has gone,
//! `grovemap demo | head -1`; a full device, `> /dev/full`), and a panic ends the command
//! before it has written its files. The commands print through [`outln!`] instead: the first
//! failed write is remembered, every later line is dropped, and the command carries on and
//! writes its files. `main` asks [`finish`] at the end: a closed pipe is the reader's choice
//! and not a failure (exit status 0), any other error (no space left, an I/O error) is
//! reported once on standard error and the exit status is 1, the files written all the same.
//!
//! Warnings go to standard error through [`warn`], which ignores write errors. When an output
//! file is standard output itself ([`report_to_stderr_if_an_output_is_stdout`]), the report
//! goes to standard error too, so the output holds only its own bytes.

use std::ffi::OsString;
use std::fmt;
use std::io::{self, Write as _};
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

/// The first error writing standard output, if any.
static STDOUT_FAILURE: Mutex<Option<io::Error>> = Mutex::new(None);

/// Whether the console report goes to standard error: set when an output file is standard
/// output itself (`--csv /dev/stdout`), whose bytes the report would otherwise corrupt.
static REPORT_TO_STDERR: AtomicBool = AtomicBool::new(false);

/// Sends the console report to standard error when one of `args` (a path, or the value of a
/// `--flag=path`) names the file standard output is: `/dev/stdout`, `/dev/fd/1`, or the file
/// the shell redirected it to (`--out so.csv > so.csv`), or `-` (which an output flag reads as
/// `/dev/stdout`, see [`crate::parse::output_file`]). Outputs written there then hold only
/// their own bytes. Only a regular file, a pipe or a socket counts: standard output on a
/// terminal or `/dev/null` is not corrupted by the report. (An input that is the same file as
/// standard output also counts; the report is then on standard error, which is harmless.)
pub fn report_to_stderr_if_an_output_is_stdout(args: impl IntoIterator<Item = OsString>) {
    use std::os::fd::AsFd as _;
    use std::os::unix::fs::{FileTypeExt as _, MetadataExt as _};
    let Ok(fd) = io::stdout().as_fd().try_clone_to_owned() else {
        return;
    };
    let Ok(out) = std::fs::File::from(fd).metadata() else {
        return;
    };
    // Standard output sent to /dev/null (or another device) is not corrupted by the report.
    if !(out.is_file() || out.file_type().is_fifo() || out.file_type().is_socket()) {
        return;
    }
    let is_stdout =
        |p: &Path| std::fs::metadata(p).is_ok_and(|m| m.dev() == out.dev() && m.ino() == out.ino());
    for arg in args {
        // `--csv=/dev/stdout`: the value after the first `=` of a long flag.
        let value = arg
            .to_str()
            .and_then(|a| a.strip_prefix("--"))
            .and_then(|a| a.split_once('='))
            .map(|(_, v)| Path::new(v));
        let dash = arg == "-" || value == Some(Path::new("-"));
        if dash || is_stdout(Path::new(&arg)) || value.is_some_and(is_stdout) {
            REPORT_TO_STDERR.store(true, Ordering::Relaxed);
            return;
        }
    }
}

/// Writes one line (`args` and a newline) to standard output, unless an earlier write failed;
/// remembers the first failure instead of panicking. Use it through [`outln!`].
pub fn line(args: fmt::Arguments<'_>) {
    let mut failure = STDOUT_FAILURE
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if failure.is_some() {
        return;
    }
    if REPORT_TO_STDERR.load(Ordering::Relaxed) {
        let mut err = io::stderr().lock();
        let _ = err.write_fmt(args).and_then(|()| err.write_all(b"\n"));
        return;
    }
    let mut out = io::stdout().lock();
    if let Err(e) = out.write_fmt(args).and_then(|()| out.write_all(b"\n")) {
        *failure = Some(e);
    }
}

/// Writes `warning: ...` to standard error (errors writing it are ignored: a warning must not
/// stop a run).
pub fn warn(args: fmt::Arguments<'_>) {
    let _ = writeln!(io::stderr().lock(), "warning: {args}");
}

/// Flushes standard output and returns the first error writing it, if any, taking it (a
/// second call returns `None` unless something failed since).
pub fn finish() -> Option<io::Error> {
    let mut failure = STDOUT_FAILURE
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if failure.is_none()
        && let Err(e) = io::stdout().lock().flush()
    {
        *failure = Some(e);
    }
    failure.take()
}

/// Gives `bar`'s template a `{rate}` key: items per second with a unit prefix and one decimal
/// ("1.9 M/s"; indicatif's `{per_sec}` prints "1,937,911.7187/s").
pub fn with_rate(bar: indicatif::ProgressBar) -> indicatif::ProgressBar {
    let style = bar.style().with_key(
        "rate",
        |state: &indicatif::ProgressState, w: &mut dyn fmt::Write| {
            let _ = w.write_str(&rate(state.per_sec()));
        },
    );
    bar.with_style(style)
}

/// `per_s` items per second with a unit prefix: "950/s", "12.3 k/s", "1.9 M/s".
pub fn rate(per_s: f64) -> String {
    if !per_s.is_finite() || per_s < 1e3 {
        format!("{:.0}/s", if per_s.is_finite() { per_s } else { 0.0 })
    } else if per_s < 1e6 {
        format!("{:.1} k/s", per_s / 1e3)
    } else {
        format!("{:.1} M/s", per_s / 1e6)
    }
}

/// `println!` that does not panic: see the [module docs](self).
macro_rules! outln {
    () => {
        $crate::console::line(format_args!(""))
    };
    ($($arg:tt)*) => {
        $crate::console::line(format_args!($($arg)*))
    };
}

/// `eprintln!("warning: ...")` that does not panic.
macro_rules! warnln {
    ($($arg:tt)*) => {
        $crate::console::warn(format_args!($($arg)*))
    };
}

pub(crate) use {outln, warnln};

/// Warns of the ROS 2 bag options given for a log that is not a bag (`--topic`,
/// `--tf-odometry`): they are ignored for it, as `--frame-rate` is for a laser log.
pub(crate) fn warn_bag_options_ignored(
    format: grovemap_io::LogFormat,
    topic: bool,
    tf_odometry: bool,
) {
    use grovemap_io::LogFormat as F;
    if matches!(format, F::Mcap | F::Db3) {
        return;
    }
    for (given, flag) in [(topic, "--topic"), (tf_odometry, "--tf-odometry")] {
        if given {
            warnln!(
                "{flag} applies to ROS 2 bags only: ignored for this {} log",
                format.name()
            );
        }
    }
}

/// Warns of a bag's scans whose frame had no chain of transforms up to the robot frame (before
/// them or within [`grovemap_io::rosbag::MAX_MOUNT_WAIT_S`] after them): they were posed as if
/// the scanner sat at the robot's origin.
pub(crate) fn warn_unmounted(r: &grovemap_io::LogReport) {
    for (frame, n) in &r.unmounted_frames {
        warnln!(
            "{n} scans in frame {frame:?}: no chain of transforms from it up to the robot frame was read before them or within {wait} s after them, so they are placed as if the scanner sat at the robot's origin (record /tf_static from the start of the bag, or expect the mount's offset in the map)",
            wait = grovemap_io::rosbag::MAX_MOUNT_WAIT_S
        );
    }
}

/// Says which topics a bag was read from, and warns where the map's frame is not what a ROS
/// user may assume: the poses' frame (`odom`), not `map`, and other odometry topics unused.
pub(crate) fn bag_sources(r: &grovemap_io::LogReport) {
    let (Some(scans), Some(poses)) = (&r.scan_topic, &r.pose_source) else {
        return;
    };
    outln!("bag: scans from {scans}; robot poses from {poses}");
    let other_odometry: Vec<&str> = r
        .other
        .keys()
        .filter(|k| k.ends_with("(nav_msgs/msg/Odometry)"))
        .map(String::as_str)
        .collect();
    if !other_odometry.is_empty() {
        warnln!(
            "the bag has other odometry topics, not used: {} (the first odometry topic seen gives the poses; to take poses from /tf instead, give --tf-odometry PARENT,CHILD)",
            other_odometry.join(", ")
        );
    }
    for (child, parent) in &r.transforms {
        let is_odom = |f: &str| f.trim_start_matches('/').rsplit('/').next() == Some("odom");
        if is_odom(child) {
            warnln!(
                "the bag has the transform {parent} -> {child}: it is not applied; the map (and its pictures and Nav2 masks) is in the odometry's frame, {child}, as the robot poses are"
            );
        }
    }
}

/// Warns of the scans whose stamp ran ahead of their neighbours and was taken as a glitch.
pub(crate) fn warn_clock_glitches(r: &grovemap_io::LogReport, input: &std::path::Path) {
    for g in &r.clock_glitches {
        let what = if g.scans == 1 {
            format!("the scan stamped {} s", g.stamp_s)
        } else {
            format!(
                "{} scans in a row from this one (stamped {} s)",
                g.scans, g.stamp_s
            )
        };
        warnln!(
            "{}:{}: {what} ran ahead of the scans around it ({}from line {} the clock went on at {} s): taken as a clock glitch (glitched scans restamped between their neighbours; the ones between were skipped)",
            input.display(),
            g.line,
            g.before_s.map_or_else(String::new, |b| format!(
                "the scan before was stamped {b} s; "
            )),
            g.resumed_line,
            g.resumed_s
        );
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn rates_have_a_unit_prefix_and_one_decimal() {
        assert_eq!(super::rate(1_937_911.718_7), "1.9 M/s");
        assert_eq!(super::rate(12_345.0), "12.3 k/s");
        assert_eq!(super::rate(950.4), "950/s");
        assert_eq!(super::rate(f64::NAN), "0/s");
    }
}
