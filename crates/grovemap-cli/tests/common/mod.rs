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

/// Decodes the PNG at `path` whole (every chunk's CRC and the compressed data checked) and
/// asserts that it is an RGB picture at least `min_px` pixels on each side with at least one
/// pixel in a thousand in colour (channels more than 80 apart; frames, axes and text are
/// grey). This catches a truncated, corrupt, tiny or all-grey file; what the picture shows is
/// checked by the library's tests of the renderers (`grovemap-io/tests/plot.rs`).
pub fn assert_picture(path: &std::path::Path, min_px: u32) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder
        .read_info()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size().expect("PNG buffer size")];
    let info = reader
        .next_frame(&mut buf)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        info.width >= min_px && info.height >= min_px,
        "{}: {} x {} px",
        path.display(),
        info.width,
        info.height
    );
    let channels = info.color_type.samples();
    assert!(channels >= 3, "{}: {:?}", path.display(), info.color_type);
    let pixels = (info.width * info.height) as usize;
    let coloured = (0..info.height as usize)
        .flat_map(|y| (0..info.width as usize).map(move |x| (x, y)))
        .filter(|&(x, y)| {
            let p = &buf[y * info.line_size + x * channels..][..3];
            p.iter().max().unwrap_or(&0) - p.iter().min().unwrap_or(&0) > 80
        })
        .count();
    assert!(
        coloured * 1000 >= pixels,
        "{}: only {coloured} of {pixels} pixels in colour",
        path.display()
    );
}

/// Runs `grovemap` with `args` and asserts that it fails with a message holding every one of
/// `want`; returns the message.
pub fn refused(args: &[&str], want: &[&str]) -> String {
    let o = grovemap(args);
    assert!(!o.status.success(), "grovemap {args:?} succeeded");
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    for w in want {
        assert!(stderr.contains(w), "{w:?} not in: {stderr}");
    }
    stderr
}
