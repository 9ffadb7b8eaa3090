//! Running the `grovemap` binary from the integration tests.

#![allow(dead_code)] // each test file uses what it needs

use std::path::PathBuf;
use std::process::{Command, Output};

/// `grovemap args`, its status and output.
pub fn grovemap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_grovemap"))
        .args(args)
        .output()
        .expect("run grovemap")
}

/// `grovemap args`, asserted to succeed; its standard output.
pub fn grovemap_ok(args: &[&str]) -> String {
    let o = grovemap(args);
    assert!(
        o.status.success(),
        "grovemap {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A fresh, empty directory for one test (`tag` names the test file, `name` the test).
pub fn scratch_dir(tag: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grovemap-{tag}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create scratch directory");
    d
}

/// The shared data sets' locator, one source for both crates' tests.
#[path = "../../../grovemap-io/tests/common/mod.rs"]
mod io_common;
#[allow(unused_imports)] // each test file uses what it needs
pub use io_common::shared_data;

/// The number after `key` in a command's output (e.g. "offered: " -> 12345).
pub fn number_after(text: &str, key: &str) -> u64 {
    let start = text
        .find(key)
        .unwrap_or_else(|| panic!("{key:?} in {text}"))
        + key.len();
    text[start..]
        .chars()
        .take_while(char::is_ascii_digit)
        .collect::<String>()
        .parse()
        .unwrap()
}

/// Three beams at -0.5, 0 and 0.5 rad (0.05 to 30 m) with `ranges_m`, stamped `t_s`, in the
/// laser frame of `writer`: the scans the tests write into bags of their own.
pub fn three_beam_scan<W: std::io::Write + std::io::Seek>(
    writer: &grovemap_io::rosbag::BagWriter<W>,
    t_s: f64,
    ranges_m: [f32; 3],
) -> grovemap_io::rosbag::LaserScanMsg {
    grovemap_io::rosbag::LaserScanMsg {
        stamp_s: t_s,
        frame_id: writer.topics().laser_frame.clone(),
        angle_min_rad: -0.5,
        angle_max_rad: 0.5,
        angle_increment_rad: 0.5,
        range_min_m: 0.05,
        range_max_m: 30.0,
        ranges_m: ranges_m.to_vec(),
    }
}
