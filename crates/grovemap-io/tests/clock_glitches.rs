//! Scans stamped ahead of their neighbours (clock glitches) in the text logs: returned
//! restamped between the scans around them, in order, with nothing else held up for long.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use grovemap_io::{
    ClockGlitch, LogFormat, LogOptions, LogReader, LogRecord, LogReport, MAX_GLITCH_BURST,
    MAX_HELD_RECORDS, ScanRecord,
};

fn read(
    text: &str,
    format: LogFormat,
    strict: bool,
) -> (Vec<Result<LogRecord, String>>, LogReport) {
    let options = LogOptions {
        strict,
        ..LogOptions::default()
    };
    let mut r = LogReader::new(text.as_bytes(), "g.log".as_ref(), format, options).unwrap();
    let items = r.by_ref().map(|i| i.map_err(|e| e.to_string())).collect();
    (items, r.report().clone())
}

fn scans(items: &[Result<LogRecord, String>]) -> Vec<&ScanRecord> {
    items
        .iter()
        .filter_map(|r| match r {
            Ok(LogRecord::Scan(s)) => Some(s),
            _ => None,
        })
        .collect()
}

/// A scans CSV of `n` scans at 10 Hz, the ones in `ahead` stamped `jump` s later.
fn csv(n: u32, ahead: std::ops::Range<u32>, jump: f64) -> String {
    (0..n)
        .map(|i| {
            let t = 0.1 * f64::from(i) + if ahead.contains(&i) { jump } else { 0.0 };
            format!("{t},0,0,0,-1.5707963,1.5707963,30,30,1.85,1.0\n")
        })
        .collect()
}

#[test]
fn a_glitched_scan_is_restamped_between_its_neighbours() {
    // The tenth of forty scans (line 10) is stamped 99999 s.
    let (items, report) = read(&csv(40, 9..10, 99_999.0), LogFormat::ScanCsv, false);
    let got = scans(&items);
    // Line 11 disowns it and is skipped; line 12 confirms the glitch.
    assert_eq!(got.len(), 39);
    let g: ClockGlitch = report.clock_glitches[0];
    assert_eq!((g.line, g.before_line, g.resumed_line), (10, Some(9), 12));
    assert!((g.stamp_s - 99_999.9).abs() < 1e-6, "{g:?}");
    let glitched = got.iter().find(|s| s.line == 10).unwrap();
    // Linear in the line between line 9 (0.8 s) and line 12 (1.1 s): 0.9 s.
    assert!(
        (glitched.stamp_s - 0.9).abs() < 1e-9,
        "{}",
        glitched.stamp_s
    );
    assert!(got.windows(2).all(|w| w[0].stamp_s < w[1].stamp_s));
    assert!(got.windows(2).all(|w| w[0].line < w[1].line));
}

#[test]
fn the_longest_burst_is_restamped_whole_and_a_longer_one_is_the_clock() {
    // MAX_GLITCH_BURST scans in a row ahead: one glitch, every one of them restamped (the
    // reader holds scans long enough for the longest burst to be confirmed).
    let burst = MAX_GLITCH_BURST as u32;
    let (items, report) = read(&csv(60, 10..10 + burst, 1000.0), LogFormat::ScanCsv, false);
    let got = scans(&items);
    assert_eq!(report.clock_glitches.len(), 1, "{report:?}");
    assert_eq!(report.clock_glitches[0].scans, burst);
    assert_eq!(got.len(), 59);
    assert!(
        got.iter().all(|s| s.stamp_s < 100.0),
        "a scan kept its stamp"
    );
    assert!(got.windows(2).all(|w| w[0].stamp_s < w[1].stamp_s));
    // One more and the run ahead is the clock: the stamps are as logged, the scans after
    // it go back and are skipped.
    let (items, report) = read(&csv(60, 10..11 + burst, 1000.0), LogFormat::ScanCsv, false);
    assert!(report.clock_glitches.is_empty());
    let got = scans(&items);
    assert_eq!(
        got.iter().filter(|s| s.stamp_s > 1000.0).count(),
        burst as usize + 1
    );
}

/// A CARMEN log: an ODOM line before each FLASER; the FLASER of scan `glitch` is stamped
/// 5000 s ahead.
fn carmen(n: u32, glitch: u32) -> String {
    let mut text = String::new();
    for i in 0..n {
        let t = 0.1 * f64::from(i);
        let x = 0.01 * f64::from(i);
        text += &format!("ODOM {x} 0 0 0.1 0 0 {t} host {t}\n");
        let ts = if i == glitch { t + 5000.0 } else { t + 0.05 };
        text += &format!("FLASER 3 1.0 2.0 3.0 {x} 0 0 {x} 0 0 {ts} host {ts}\n");
    }
    text
}

#[test]
fn carmen_records_keep_their_order_and_the_glitched_scan_its_pose() {
    let (items, report) = read(&carmen(30, 12), LogFormat::Carmen, false);
    assert_eq!(report.clock_glitches.len(), 1, "{report:?}");
    let lines: Vec<u64> = items.iter().map(|r| r.as_ref().unwrap().line()).collect();
    assert!(lines.windows(2).all(|w| w[0] < w[1]), "{lines:?}");
    let got = scans(&items);
    assert_eq!(got.len(), 29);
    // Scan 12 is line 26; the clock resumed at scan 14 (line 30), after scan 11 (line 24).
    let g = report.clock_glitches[0];
    assert_eq!((g.before_line, g.line, g.resumed_line), (Some(24), 26, 30));
    let s = got.iter().find(|s| s.line == 26).unwrap();
    assert!(
        (s.stamp_s - (1.15 + 0.5 * 0.2)).abs() < 1e-9,
        "{}",
        s.stamp_s
    );
    assert!((s.pose.unwrap().x_m - 0.12).abs() < 1e-12);
    // The odometry is not restamped: its own stamps were right.
    let odom: Vec<f64> = items
        .iter()
        .filter_map(|r| match r {
            Ok(LogRecord::Odometry(o)) => Some(o.stamp_s),
            _ => None,
        })
        .collect();
    assert_eq!(odom.len(), 30);
    assert!(odom.windows(2).all(|w| w[0] < w[1]));
}

#[test]
fn held_records_come_before_the_error_that_ends_a_strict_read() {
    let mut text = csv(10, 0..0, 0.0);
    text += "not,a,scan\n";
    let (items, _) = read(&text, LogFormat::ScanCsv, true);
    assert_eq!(items.len(), 11);
    assert!(items[..10].iter().all(Result::is_ok));
    assert!(
        items[10].as_ref().unwrap_err().contains("g.log"),
        "{items:?}"
    );
}

#[test]
fn a_scan_is_not_held_behind_more_than_max_held_records() {
    // One scan, then more odometry than the reader holds, then another scan.
    let mut text = String::from("FLASER 3 1.0 2.0 3.0 0 0 0 0 0 0 0.05 host 0.05\n");
    let n = MAX_HELD_RECORDS + 10;
    for i in 0..n {
        let t = 0.1 + 1e-4 * i as f64;
        text += &format!("ODOM 0 0 0 0 0 0 {t} host {t}\n");
    }
    text += "FLASER 3 1.0 2.0 3.0 0 0 0 0 0 0 9.0 host 9.0\n";
    let mut r = LogReader::new(
        text.as_bytes(),
        "long.log".as_ref(),
        LogFormat::Carmen,
        LogOptions::default(),
    )
    .unwrap();
    let first = r.next().unwrap().unwrap();
    assert!(matches!(first, LogRecord::Scan(_)));
    // Released once MAX_HELD_RECORDS records waited behind it, not at the end of the log.
    assert!(
        r.report().odometry <= MAX_HELD_RECORDS as u64,
        "{}",
        r.report().odometry
    );
    assert_eq!(r.count(), n + 1);
}
