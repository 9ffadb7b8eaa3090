//! Log readers refuse values that cannot be real and logs that give nothing usable (issues 3,
//! 10, 12, 13 of the input review): each bad value is a malformed line named `file:line`
//! (an error under `strict`), and an unusable log ends with `Error::UnusableLog`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use grovemap_io::{Error, LogFormat, LogOptions, LogReader, LogRecord, LogReport};

const HEADER: &str = "t,x,y,theta,angle_min,angle_increment,range_max,r0,r1,r2\n";
const GOOD_ROW: &str = "0.0,1,2,0.5,-1.57,1.57,30,1,2,3\n";

/// Reads `text` in `format`; the records, the report and the final error if any.
fn read(text: &str, name: &str, format: LogFormat) -> (Vec<LogRecord>, LogReport, Option<Error>) {
    let mut r = LogReader::new(
        text.as_bytes(),
        name.as_ref(),
        format,
        LogOptions::default(),
    )
    .unwrap();
    let mut records = Vec::new();
    let mut error = None;
    for item in r.by_ref() {
        match item {
            Ok(rec) => records.push(rec),
            Err(e) => error = Some(e),
        }
    }
    (records, r.report().clone(), error)
}

fn strict_error(text: &str, name: &str, format: LogFormat) -> String {
    let options = LogOptions {
        strict: true,
        ..LogOptions::default()
    };
    let r = LogReader::new(text.as_bytes(), name.as_ref(), format, options).unwrap();
    r.into_iter()
        .find_map(Result::err)
        .expect("an error")
        .to_string()
}

#[test]
fn issue_13_impossible_scan_csv_values_are_malformed_lines() {
    let bad_rows = [
        ("0.1,1,2,0.5,-100,1.57,30,1,2,3", "angle_min is -100"),
        ("0.1,1,2,0.5,-1.57,10,30,1,2,3", "angle_increment is 10"),
        ("0.1,1,2,1e300,-1.57,1.57,30,1,2,3", "theta is 1e300"),
        ("0.1,1e308,2,0.5,-1.57,1.57,30,1,2,3", "x is 1e308"),
        ("1e300,1,2,0.5,-1.57,1.57,30,1,2,3", "t is 1e300"),
        ("0.1,1,2,0.5,-1.57,1.57,-5,1,2,3", "range_max is -5"),
    ];
    for (row, want) in bad_rows {
        // Enough good rows that the file as a whole stays usable.
        let text = format!("{HEADER}{GOOD_ROW}{row}\n");
        let (recs, rep, err) = read(&text, "scans.csv", LogFormat::ScanCsv);
        assert!(err.is_none(), "{row}: {err:?}");
        assert_eq!((recs.len(), rep.malformed), (1, 1), "{row}");
        let msg = rep.problems[0].to_string();
        assert!(msg.starts_with("scans.csv:3: "), "{msg}");
        assert!(msg.contains(want), "{row}: {msg}");
        // Only what is wrong is named (issue 12): range_max -5 does not blame the increment.
        if want.starts_with("range_max") {
            assert!(!msg.contains("angle_increment"), "{msg}");
        }
        let strict = strict_error(&text, "scans.csv", LogFormat::ScanCsv);
        assert!(strict.contains(want), "{strict}");
        assert!(!strict.contains("skipped"), "{strict}");
    }
}

#[test]
fn issue_12_a_huge_finite_range_is_at_max_range_not_infinite() {
    let text = format!("{HEADER}0.0,1,2,0.5,-1.57,1.57,30,1e308,2,3\n");
    let (recs, rep, _) = read(&text, "scans.csv", LogFormat::ScanCsv);
    let LogRecord::Scan(s) = &recs[0] else {
        panic!()
    };
    assert_eq!(s.ranges_m[0], f32::MAX);
    assert_eq!(rep.non_finite_ranges, 0);
}

#[test]
fn issue_13_carmen_headings_and_bad_laser_max() {
    let good = "FLASER 4 1 2 3 4 0.5 0.25 0.1 0.5 0.25 0.1 12.5 pippo 12.6";
    let bad_theta = good.replace(" 0.5 0.25 0.1 0.5", " 0.5 0.25 1e10 0.5");
    let (recs, rep, err) = read(
        &format!("{good}\n{bad_theta}\n"),
        "t.log",
        LogFormat::Carmen,
    );
    assert!(err.is_none());
    assert_eq!((recs.len(), rep.malformed), (1, 1));
    assert!(
        rep.problems[0].message.contains("laser theta is 1e10"),
        "{rep:?}"
    );
    for v in ["nan", "inf", "-3", "0", "abc"] {
        let text = format!("PARAM robot_front_laser_max {v} nohost 0\n{good}\n");
        let (recs, rep, _) = read(&text, "t.log", LogFormat::Carmen);
        let LogRecord::Scan(s) = &recs[0] else {
            panic!()
        };
        assert_eq!(s.range_max_m, 49.9);
        assert_eq!(rep.malformed, 1, "{v}");
        let msg = rep.problems[0].to_string();
        assert!(
            msg.starts_with("t.log:1: PARAM robot_front_laser_max is") && msg.contains("49.9 m"),
            "{msg}"
        );
    }
}

#[test]
fn issue_10_an_obsmat_frame_beyond_any_time_is_refused() {
    let text = "780 1 0 0 0 0 0 0\n1e300 2 0 0 0 0 0 0\n";
    let (recs, rep, _) = read(text, "eth_hotel/obsmat.txt", LogFormat::Pedestrians);
    assert_eq!((recs.len(), rep.malformed), (1, 1));
    assert!(
        rep.problems[0].to_string().contains(":2: the frame number"),
        "{rep:?}"
    );
    assert_eq!(rep.frame_rate.unwrap().hz, 25.0);
}

#[test]
fn issue_3_unusable_logs_end_with_an_error() {
    let carmen = "PARAM robot_front_laser_max 30 nohost 0\n".to_owned()
        + &"FLASER 4 1 2 3 4 0.5 0.25 0.1 0.5 0.25 0.1 12.5 pippo 12.6\n".repeat(30);
    for (text, format, want) in [
        ("", LogFormat::Carmen, "empty"),
        (carmen.as_str(), LogFormat::ScanCsv, "no laser scan"),
        (
            "780 1 0 0 0 0 0 0\n786 1 0 0 0 0 0 0\n",
            LogFormat::Carmen,
            "not a CARMEN log",
        ),
        (
            "ODOM 1 2 3 0 0 0 5 h 5\n",
            LogFormat::Carmen,
            "no laser scan",
        ),
    ] {
        let (_, _, err) = read(text, "f", format);
        let e = err.unwrap_or_else(|| panic!("{text:?} read as {format:?}"));
        assert!(matches!(e, Error::UnusableLog { .. }), "{e}");
        assert!(e.to_string().contains(want), "{e}");
    }
    // A header of unknown columns: every row would be misread, so the read stops at it.
    let (recs, _, err) = read("a,b,c\n1,2,3\n", "f", LogFormat::ScanCsv);
    let e = err.unwrap();
    assert!(
        recs.is_empty() && matches!(e, Error::Log { line: 1, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("has no column t, x, y"), "{e}");
    // Mostly unreadable: one scan among 20 bad lines.
    let text = format!("{HEADER}{GOOD_ROW}{}", "1,2,3\n".repeat(20));
    let (_, _, err) = read(&text, "f.csv", LogFormat::ScanCsv);
    assert!(err.unwrap().to_string().contains("could not be read"));
    // A long garbage field is echoed cut short.
    let text = format!("FLASER {}\n", "x".repeat(5000));
    let (_, rep, _) = read(&text, "g.log", LogFormat::Carmen);
    assert!(rep.problems[0].message.len() < 200, "{}", rep.problems[0]);
}

#[test]
fn a_compressed_log_is_named_as_such() {
    let dir = std::env::temp_dir().join(format!("grovemap-compressed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (name, bytes, kind, tool) in [
        (
            "a.log.gz",
            &b"\x1f\x8b\x08\x00\x00\x00\x00\x00"[..],
            "gzip",
            "gunzip",
        ),
        ("a.log.bz2", &b"BZh91AY&SY"[..], "bzip2", "bunzip2"),
        ("a.log.xz", &b"\xfd7zXZ\x00\x00"[..], "xz", "unxz"),
        ("a.log.zst", &b"\x28\xb5\x2f\xfd\x00"[..], "zstd", "unzstd"),
    ] {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        let msg = grovemap_io::sniff_format(&p).unwrap_err().to_string();
        assert!(
            msg.contains(&format!("a {kind}-compressed file")) && msg.contains(tool),
            "{msg}"
        );
    }
    // A text line that merely starts like bzip2's magic is not taken for it.
    let p = dir.join("b.log");
    std::fs::write(&p, "BZhello 1 2 3\n").unwrap();
    let msg = grovemap_io::sniff_format(&p).map_or_else(|e| e.to_string(), |f| format!("{f:?}"));
    assert!(!msg.contains("compressed"), "{msg}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Writes `bytes` to `name` in a fresh directory of this test run.
fn file(test: &str, name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("grovemap-bounds-{test}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Reads the file at `path` to its end (format recognised when `format` is `None`); the error
/// that ended it.
fn open_error(path: &std::path::Path, format: Option<LogFormat>) -> String {
    match LogReader::open(path, format, LogOptions::default()) {
        Err(e) => e.to_string(),
        Ok(mut r) => r
            .by_ref()
            .find_map(Result::err)
            .map(|e| e.to_string())
            .unwrap_or_else(|| panic!("{} read without an error", path.display())),
    }
}

#[test]
fn carmen_messages_that_cannot_be_read_are_named_with_the_first_error() {
    // Extra fields, and a declared range count that disagrees with the fields.
    let extra = "FLASER 4 1 2 3 4 0.5 0.25 0.1 0.5 0.25 0.1 12.5 pippo 12.6 extra\n".repeat(5);
    let count = "FLASER 6 1 2 3 4 0.5 0.25 0.1 0.5 0.25 0.1 12.5 pippo 12.6\n".repeat(5);
    for (name, text) in [("extra.log", extra), ("count.log", count)] {
        let p = file("carmen-unreadable", name, text.as_bytes());
        let e = open_error(&p, None);
        assert!(!e.contains("not a CARMEN log"), "{e}");
        assert!(
            e.contains("5 of them are CARMEN messages") && e.contains("could not be read"),
            "{e}"
        );
        assert!(e.contains(&format!("the first, {name}:1: ")), "{e}");
        assert!(e.contains("FLASER"), "{e}");
    }
    // Lines that are no CARMEN message at all still say so.
    let p = file("carmen-unreadable", "none.log", b"780 1 0 0 0 0 0 0\n");
    assert!(open_error(&p, Some(LogFormat::Carmen)).contains("not a CARMEN log"));
}

#[test]
fn the_format_advice_is_given_only_when_the_format_was_guessed() {
    let text = "ODOM 1 2 3 0 0 0 5 h 5\n";
    let p = file("advice", "odom.log", text.as_bytes());
    let guessed = open_error(&p, None);
    assert!(guessed.contains("give --format if"), "{guessed}");
    let given = open_error(&p, Some(LogFormat::Carmen));
    assert!(given.contains("no laser scan"), "{given}");
    assert!(!given.contains("--format"), "{given}");
    // Recognising alone (a caller without a format choice) gives no advice; opening does.
    let p = file("advice", "what.txt", b"hello world\n");
    let sniffed = grovemap_io::sniff_format(&p).unwrap_err().to_string();
    assert!(sniffed.contains("cannot tell the log format"), "{sniffed}");
    assert!(!sniffed.contains("give the format"), "{sniffed}");
    assert!(open_error(&p, None).contains("--format"));
    // An empty file has no format to give.
    let p = file("advice", "empty.txt", b"");
    let e = grovemap_io::sniff_format(&p).unwrap_err().to_string();
    assert!(
        e.contains("the file is empty") && !e.contains("format explicitly"),
        "{e}"
    );
}

#[test]
fn a_map_file_or_binary_given_as_a_log_is_named_and_not_echoed() {
    let mut map = b"GROVEMAP\x02\x00\x00\x00".to_vec();
    map.extend_from_slice(&[0, 1, 2, 255, 254, 10, 65]);
    let p = file("binary", "m.grovemap", &map);
    let e = grovemap_io::sniff_format(&p).unwrap_err().to_string();
    assert!(e.contains("a grovemap map file, not a robot log"), "{e}");
    assert!(e.contains("grovemap info"), "{e}");
    assert!(!e.contains("\\u{2}") && !e.contains("\\0"), "{e}");
    let p = file(
        "binary",
        "blob.bin",
        b"\x7fELF\x02\x01\x01\x00\x00\x00\x00\x00\x00\x00\x00\x00\x03\x00,x",
    );
    let e = grovemap_io::sniff_format(&p).unwrap_err().to_string();
    assert!(e.contains("a binary file"), "{e}");
    assert!(e.contains("7f 45 4c 46 02 01 01 00"), "{e}");
    assert!(!e.contains("ELF") && !e.contains("\\0"), "{e}");
    // Not UTF-8 at all.
    let p = file("binary", "latin1.txt", b"caf\xe9 1 2 3\n");
    assert!(
        grovemap_io::sniff_format(&p)
            .unwrap_err()
            .to_string()
            .contains("a binary file")
    );
}

#[test]
fn non_finite_options_are_named_a_positive_finite_number() {
    for options in [
        LogOptions {
            nominal_period_s: f64::INFINITY,
            ..LogOptions::default()
        },
        LogOptions {
            range_max_m: Some(f64::INFINITY),
            ..LogOptions::default()
        },
        LogOptions {
            frame_rate_hz: Some(f64::INFINITY),
            ..LogOptions::default()
        },
    ] {
        let e = LogReader::new(&b""[..], "f".as_ref(), LogFormat::Carmen, options)
            .unwrap_err()
            .to_string();
        assert!(e.contains("a positive finite number"), "{e}");
    }
}
