//! Defects a probe of the command line found (session of 2026-12-25): each test is one
//! defect, named for what now holds.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

mod common;

use common::{assert_picture, grovemap, grovemap_ok, refused, scratch_dir};
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    scratch_dir("probe", name)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Ten scans from (0, 0) facing +x, three beams: a tree 2 m ahead, something 1 m to the left.
fn scans(dir: &Path) -> PathBuf {
    let log = dir.join("scans.csv");
    let mut text = String::from("t,x,y,theta,angle_min,angle_increment,range_max,r0,r1,r2\n");
    for i in 0..10 {
        text += &format!("{}.0,0,0,0,-1.5707963,1.5707963,30,30,1.85,1.0\n", i);
    }
    std::fs::write(&log, text).unwrap();
    log
}

/// A demo map to export and render.
fn demo_map(dir: &Path) -> PathBuf {
    let out = dir.join("demo");
    grovemap_ok(&[
        "demo",
        "--observations",
        "20000",
        "--quota",
        "500",
        "--out",
        s(&out),
    ]);
    out.join("map.grovemap")
}

#[test]
fn map_refuses_to_write_over_its_grove() {
    let dir = scratch("grove-as-output");
    let log = scans(&dir);
    let trees = dir.join("trees.csv");
    std::fs::write(&trees, "x,y\n2.0,0.0\n").unwrap();
    let before = std::fs::read(&trees).unwrap();
    refused(
        &[
            "map",
            "--input",
            s(&log),
            "--grove",
            s(&trees),
            "--out",
            s(&trees),
        ],
        &["this output is the input"],
    );
    assert_eq!(std::fs::read(&trees).unwrap(), before);
}

#[test]
fn a_log_with_no_valid_return_leaves_the_map_alone() {
    let dir = scratch("nothing-to-map");
    let log = scans(&dir);
    let out = dir.join("m.grovemap");
    grovemap_ok(&["map", "--input", s(&log), "--out", s(&out)]);
    let before = std::fs::read(&out).unwrap();
    // Every return is at or beyond the given maximum (CSV scans carry theirs: make a log
    // whose maximum is below every reading).
    let short = dir.join("short.csv");
    let text = std::fs::read_to_string(&log)
        .unwrap()
        .replace(",30,30,", ",0.5,30,");
    std::fs::write(&short, text).unwrap();
    refused(
        &["map", "--input", s(&short), "--out", s(&out)],
        &["nothing to map (no valid return"],
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        before,
        "the old map is intact"
    );
    // Valid returns that are all trees, with no looks: nothing either.
    let trees = dir.join("trees.csv");
    std::fs::write(&trees, "x,y\n2.0,0.0\n0.0,1.0\n").unwrap();
    refused(
        &[
            "map",
            "--input",
            s(&log),
            "--grove",
            s(&trees),
            "--slam",
            "false",
            "--no-looks",
            "--out",
            s(&out),
        ],
        &["every valid return was on a tree"],
    );
    assert_eq!(std::fs::read(&out).unwrap(), before);
    // With looks, the same log is a real map: the places seen and found free.
    let free = dir.join("free.grovemap");
    grovemap_ok(&[
        "map",
        "--input",
        s(&log),
        "--grove",
        s(&trees),
        "--slam",
        "false",
        "--out",
        s(&free),
    ]);
    assert!(free.is_file());
}

#[test]
fn export_checks_every_setting_and_output_before_writing() {
    let dir = scratch("export-upfront");
    let map = demo_map(&dir);
    let (csv, npy, mask) = (dir.join("g.csv"), dir.join("g.npy"), dir.join("mask"));
    for (extra, what) in [
        (vec!["--k", "-1"], "k = -1"),
        (vec!["--p-min", "2"], "p_min = 2"),
        (vec!["--mask-name", ""], "not a plain file name"),
    ] {
        let mut args = vec![
            "export",
            s(&map),
            "--csv",
            s(&csv),
            "--npy",
            s(&npy),
            "--nav2-mask",
            s(&mask),
        ];
        args.extend(extra);
        refused(&args, &[what]);
        assert!(!csv.exists() && !npy.exists() && !mask.exists(), "{what}");
    }
    // A CSV where the mask's PGM goes: one would overwrite the other.
    let pgm = mask.join("speed_mask.pgm");
    refused(
        &["export", s(&map), "--nav2-mask", s(&mask), "--csv", s(&pgm)],
        &["two outputs are the same file"],
    );
    assert!(!mask.exists());
}

#[test]
fn a_bag_must_be_an_mcap_file_name() {
    let dir = scratch("bag-name");
    let out = dir.join("sim");
    let bag = out.join("report.json");
    refused(
        &[
            "simulate",
            "weeds",
            "--rows",
            "2",
            "--trees-per-row",
            "2",
            "--out",
            s(&out),
            "--bag",
            s(&bag),
        ],
        &["must end in .mcap"],
    );
    assert!(!out.join("report.json").exists());
}

#[test]
fn simulate_slam_log_may_go_into_a_new_out_directory() {
    let dir = scratch("slam-log-dir");
    let out = dir.join("new");
    let log = out.join("run.csv");
    grovemap_ok(&[
        "simulate",
        "slam",
        "--rows",
        "3",
        "--trees-per-row",
        "4",
        "--laps",
        "1",
        "--out",
        s(&out),
        "--log",
        s(&log),
    ]);
    assert!(log.is_file() && out.join("run.truth.csv").is_file());
}

#[test]
fn reversed_rectangles_are_refused() {
    let dir = scratch("reversed");
    let map = demo_map(&dir);
    let png = dir.join("x.png");
    for args in [
        vec!["query", s(&map), "--rect", "10,10,0,0"],
        vec!["render", s(&map), "--out", s(&png), "--extent", "10,0,0,10"],
        vec!["render", s(&map), "--out", s(&png), "--zoom", "0,10,10,0"],
    ] {
        refused(&args, &["X0 <= X1 and Y0 <= Y1"]);
    }
    assert!(!png.exists());
}

#[test]
fn an_outlier_that_fixes_the_stores_frame_is_named_and_nothing_is_written() {
    let dir = scratch("frame-outlier");
    // A clock that starts at 0 for one scan, then epoch stamps: every later hit is more than
    // 1e9 s from the store's time origin.
    let log = dir.join("jump.csv");
    let mut text = String::from("0,1,2.0,0.1,-1.5708,1.5708,30,3,1,7.9\n");
    for i in 1..=20 {
        text += &format!(
            "{}.5,1,2.0,0.1,-1.5708,1.5708,30,3,1,7.9\n",
            1_735_000_000 + i
        );
    }
    std::fs::write(&log, text).unwrap();
    let out = dir.join("m.grovemap");
    let err = refused(
        &["map", "--input", s(&log), "--no-looks", "--out", s(&out)],
        &["the store rejected 60 of the 63 observations offered"],
    );
    assert!(
        err.contains("first at line 2") && err.contains("clock jump"),
        "{err}"
    );
    assert!(!out.exists());
    // A point at the origin before UTM coordinates, for `query --points`.
    let pts = dir.join("utm.csv");
    let mut text = String::from("x,y\n0,0\n");
    for i in 0..20 {
        text += &format!("{},{}\n", 500_000 + i, 4_500_000 + i);
    }
    std::fs::write(&pts, text).unwrap();
    refused(
        &["query", "--points", s(&pts), "--at", "1,1"],
        &["the store rejected 20 of 21 points"],
    );
}

#[test]
fn a_scan_whose_looks_would_not_fit_in_memory_records_none() {
    // 360 beams without return and a claimed maximum range of 1000 km: 3.6e8 looks. Each such
    // scan records no looks (said so, naming the first); here no scan has a return either, so
    // there is nothing to map.
    let dir = scratch("looks-bound");
    let log = dir.join("far.csv");
    let ranges = vec!["inf"; 360].join(",");
    let mut text = String::new();
    for i in 0..3 {
        text += &format!("{}.0,0,0,0,-3.1,0.0172,1e6,{ranges}\n", i);
    }
    std::fs::write(&log, text).unwrap();
    let out = dir.join("m.grovemap");
    let err = refused(
        &["map", "--input", s(&log), "--out", s(&out)],
        &["more than the 2097152 one scan may make", "nothing to map"],
    );
    assert!(err.contains("3 scans recorded no looks"), "{err}");
    assert!(err.contains("far.csv:1: "), "{err}");
    assert!(!out.exists());
    // Without looks the same log maps (its returns are all "no return": nothing to map).
    refused(
        &["map", "--input", s(&log), "--no-looks", "--out", s(&out)],
        &["nothing to map"],
    );
}

#[test]
fn one_future_stamped_scan_does_not_discard_the_rest_of_the_log() {
    // Forty scans at 10 Hz; the tenth is stamped 99999 s (a clock glitch).
    let dir = scratch("clock-glitch");
    let log = dir.join("glitch.csv");
    let mut text = String::new();
    for i in 0..40 {
        let t = if i == 9 { 99_999.0 } else { 0.1 * f64::from(i) };
        text += &format!("{t},0,0,0,-1.5707963,1.5707963,30,30,1.85,1.0\n");
    }
    std::fs::write(&log, text).unwrap();
    let out = dir.join("m.grovemap");
    let o = grovemap(&["map", "--input", s(&log), "--no-looks", "--out", s(&out)]);
    let (stdout, stderr) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert!(o.status.success(), "{stderr}");
    // The glitched scan and the next (which disowns it) are out of the clock's order; the
    // one after confirms the glitch and the clock goes on: 39 of the 40 scans are used.
    assert!(stdout.contains("scans used: 39 "), "{stdout}");
    assert!(
        stderr.contains("glitch.csv:10: the scan stamped 99999 s ran ahead"),
        "{stderr}"
    );
}

#[test]
fn a_wide_bandwidth_gets_coarser_default_cells_and_an_impossible_grid_is_refused() {
    let dir = scratch("wide-bandwidth");
    // A map without a grid of its own (as `map` writes them), so the default cells apply.
    let log = scans(&dir);
    let map = dir.join("m.grovemap");
    grovemap_ok(&["map", "--input", s(&log), "--out", s(&map)]);
    let png = dir.join("wide.png");
    // Cells default to a quarter of the bandwidth once it passes 0.4 m (was 0.1 m always:
    // at h = 100 m, 10^8 cells each summing every point).
    let out = grovemap_ok(&[
        "render",
        s(&map),
        "--out",
        s(&png),
        "--bandwidth",
        "100,100",
    ]);
    assert!(out.contains("cells of 25 m"), "{out}");
    // Asked for explicitly, a grid too costly to evaluate is refused with its cost: 10^8
    // cells, each window holding all 500 points of a demo map.
    let demo = demo_map(&dir);
    refused(
        &[
            "render",
            s(&demo),
            "--out",
            s(&png),
            "--bandwidth",
            "20,20",
            "--extent",
            "0,0,100,100",
            "--resolution",
            "0.01",
        ],
        &["kernel evaluations"],
    );
}

#[test]
fn tf_odometry_is_the_pose_source_even_when_the_bag_has_odometry() {
    use grovemap::Pose2;
    use grovemap_io::rosbag::{BagTopics, BagWriter};
    let dir = scratch("tf-over-odom");
    let bag = dir.join("odom.mcap");
    let mut w = BagWriter::new(
        std::fs::File::create(&bag).unwrap(),
        BagTopics::default(),
        Pose2::identity(),
    )
    .unwrap();
    for i in 0..5 {
        let t = 0.1 * f64::from(i);
        w.write_odometry(t, Pose2::new(t, 0.0, 0.0), 1.0, 0.0)
            .unwrap();
        let scan = common::three_beam_scan(&w, t, [2.0; 3]);
        w.write_scan(&scan, 0.1).unwrap();
    }
    w.finish().unwrap();
    let out = dir.join("m.grovemap");
    // Not a silent override: asked for a transform the bag lacks, nothing is mapped.
    refused(
        &[
            "map",
            "--input",
            s(&bag),
            "--tf-odometry",
            "a,b",
            "--no-looks",
            "--out",
            s(&out),
        ],
        &["--tf-odometry a,b: the bag has no transform a -> b on /tf"],
    );
    assert!(!out.exists());
    // Without the flag the odometry topic gives the poses.
    grovemap_ok(&["map", "--input", s(&bag), "--no-looks", "--out", s(&out)]);
}

#[test]
fn errors_name_their_input() {
    let dir = scratch("messages");
    let file = dir.join("afile");
    std::fs::write(&file, "x").unwrap();
    refused(
        &["demo", "--observations", "1000", "--out", s(&file)],
        &["is a file, not a directory"],
    );
    // A map file given as the grove.
    let demo = demo_map(&dir);
    let log = scans(&dir);
    let out = dir.join("m.grovemap");
    refused(
        &[
            "map",
            "--input",
            s(&log),
            "--grove",
            s(&demo),
            "--out",
            s(&out),
        ],
        &["not a grove file (TOML or a CSV of tree positions): it is a grovemap map file"],
    );
    // A negative value in a comma list reaches the flag's own check.
    let err = refused(
        &["query", s(&demo), "--bandwidth", "-1,1", "--at", "0,0"],
        &["--bandwidth \"-1,1\""],
    );
    assert!(!err.contains("unexpected argument"), "{err}");
    // Identical points: the bandwidth failure names the file and the way out.
    let same = dir.join("same.csv");
    std::fs::write(&same, "x,y\n1,1\n1,1\n1,1\n").unwrap();
    refused(
        &["query", "--points", s(&same), "--at", "1,1"],
        &["same.csv: choosing the bandwidth (give one with --bandwidth HX,HY)"],
    );
}

#[test]
fn slam_on_a_dataset_without_gps_names_the_gps_file() {
    let Some(vp) = common::shared_data("victoria-park") else {
        return;
    };
    let dir = scratch("no-gps");
    for f in ["aa3_dr.csv", "tree_detections.dat"] {
        std::fs::copy(vp.join(f), dir.join(f)).unwrap();
    }
    std::fs::write(dir.join("aa3_gpsx.csv"), "time_ms,Lo_m,La_m\n").unwrap();
    refused(
        &["slam", "--data", s(&dir), "--out", s(&dir.join("out"))],
        &["aa3_gpsx.csv: no valid GPS fix within the run's"],
    );
}

// Second probe (session of 2026-12-25, twelfth).

#[test]
fn a_dash_output_is_standard_output_and_the_report_moves_to_standard_error() {
    let dir = scratch("dash");
    let map = demo_map(&dir);
    let o = grovemap(&["export", s(&map), "--points", "-"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.starts_with("x,y,t,tag\n"), "{out}");
    assert_eq!(
        out.lines().count(),
        501,
        "a header and the 500 stored points"
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("500 stored observations"));
    // Two outputs on standard output are refused, and --append cannot read it.
    refused(
        &["export", s(&map), "--csv", "-", "--npy", "-"],
        &["two outputs are the same file"],
    );
    let log = scans(&dir);
    refused(
        &["map", "--input", s(&log), "--out", "-", "--append"],
        &["--append needs an existing map file", "not a regular file"],
    );
}

#[test]
fn outputs_that_cannot_be_written_are_refused_before_the_log_is_read() {
    let dir = scratch("early-out");
    let log = scans(&dir);
    let missing = dir.join("nowhere").join("m.grovemap");
    for (out, want) in [(s(&dir), "is a directory"), (s(&missing), "does not exist")] {
        let said = refused(&["map", "--input", s(&log), "--out", out], &[want]);
        assert!(!said.contains("read "), "the log was read first: {said}");
    }
    let said = refused(
        &[
            "map",
            "--input",
            s(&log),
            "--out",
            s(&dir.join("m.grovemap")),
            "--grid",
            "0,0,1e9,1e9",
        ],
        &["--grid"],
    );
    assert!(!said.contains("read "), "the log was read first: {said}");
    let map = demo_map(&dir);
    refused(
        &["render", s(&map), "--out", s(&dir.join("map.jpg"))],
        &["render writes PNG, not .jpg"],
    );
    refused(
        &["export", s(&map), "--npy", s(&missing)],
        &["--npy", "does not exist"],
    );
}

#[test]
fn a_pipe_without_a_format_is_refused_not_read_without_its_start() {
    use std::io::Write as _;
    use std::process::{Command, Stdio};
    let dir = scratch("pipe");
    let log = scans(&dir);
    let run = |extra: &[&str]| {
        let mut child = Command::new(env!("CARGO_BIN_EXE_grovemap"))
            .args([
                "map",
                "--input",
                "/dev/stdin",
                "--out",
                s(&dir.join("p.grovemap")),
            ])
            .args(extra)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // The whole log, then end of input; a refusal may close the pipe first.
        let _ = child
            .stdin
            .take()
            .unwrap()
            .write_all(&std::fs::read(&log).unwrap());
        child.wait_with_output().unwrap()
    };
    let o = run(&[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("give the format"),
        "{err}"
    );
    // With the format given, every scan is read.
    let o = run(&["--format", "csv"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("records: 10 scans"));
}

#[test]
fn slam_of_a_pedestrian_file_says_so_and_a_failed_run_leaves_no_directory() {
    let dir = scratch("slam-people");
    let people = dir.join("obsmat.txt");
    let mut text = String::new();
    for f in 0..20 {
        text += &format!(
            "{}.0 1.0 {}.0 0.0 {}.0 0.0 0.0 0.0\n",
            f * 6,
            0.1 * f as f64,
            0.2 * f as f64
        );
    }
    std::fs::write(&people, text).unwrap();
    let out = dir.join("ps");
    refused(
        &["slam", "--input", s(&people), "--out", s(&out)],
        &["pedestrian trajectory file", "not laser scans"],
    );
    assert!(!out.exists(), "the failed run left {}", out.display());
    let out = dir.join("tt");
    refused(
        &[
            "simulate",
            "trial",
            "--out",
            s(&out),
            "--pedestrians",
            s(&scans(&dir)),
        ],
        &["reads as a scans CSV, not a pedestrian trajectory file"],
    );
    assert!(!out.exists(), "the failed run left {}", out.display());
}

#[test]
fn an_append_whose_map_was_replaced_meanwhile_is_not_written() {
    use std::io::Write as _;
    use std::process::{Command, Stdio};
    let dir = scratch("append-race");
    let log = scans(&dir);
    let map = dir.join("m.grovemap");
    grovemap_ok(&["map", "--input", s(&log), "--out", s(&map)]);
    // The appending run waits on its input (a pipe) after loading the map; meanwhile another
    // run replaces the map; then the input arrives.
    let mut child = Command::new(env!("CARGO_BIN_EXE_grovemap"))
        .args([
            "map",
            "--input",
            "/dev/stdin",
            "--format",
            "csv",
            "--append",
        ])
        .args(["--out", s(&map)])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(300));
    grovemap_ok(&["map", "--input", s(&log), "--out", s(&map), "--append"]);
    let other = std::fs::read(&map).unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(&std::fs::read(&log).unwrap())
        .unwrap();
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    if o.status.success() {
        // Only if the machine was so slow that the other run finished before this one loaded
        // the map: then it appended to the other's map, and nothing is lost either.
        let info = grovemap_ok(&["info", s(&map)]);
        assert!(info.contains("offered: 60 valid observations"), "{info}");
    } else {
        assert!(err.contains("changed while this run appended"), "{err}");
        assert_eq!(
            std::fs::read(&map).unwrap(),
            other,
            "the other run's map is kept"
        );
    }
}

#[test]
fn append_refuses_a_map_with_sections_this_build_does_not_know() {
    let dir = scratch("append-sections");
    let log = scans(&dir);
    let map = dir.join("m.grovemap");
    grovemap_ok(&["map", "--input", s(&log), "--out", s(&map)]);
    // A newer grovemap's optional section "note", the checksum resealed.
    let bytes = std::fs::read(&map).unwrap();
    let mut b = bytes[..bytes.len() - 4].to_vec();
    b.extend_from_slice(b"note");
    b.extend_from_slice(&8u64.to_le_bytes());
    b.extend_from_slice(b"precious");
    let crc = crc32fast::hash(&b);
    b.extend_from_slice(&crc.to_le_bytes());
    std::fs::write(&map, &b).unwrap();
    // Readers skip it; an append, which would save the map without it, refuses.
    grovemap_ok(&["info", s(&map)]);
    refused(
        &["map", "--input", s(&log), "--out", s(&map), "--append"],
        &["sections this grovemap does not know (note)"],
    );
    assert_eq!(std::fs::read(&map).unwrap(), b, "the map is untouched");
}

// Defects of the probe of 2027-01 (outputs checked up front, messages that fit).

#[test]
fn soak_checks_its_json_output_before_the_run() {
    let dir = scratch("soak-json");
    for (path, want) in [
        (dir.join("nodir").join("x.json"), "does not exist"),
        (dir.clone(), "is a directory"),
    ] {
        let o = grovemap(&["soak", "--observations", "200000", "--json", s(&path)]);
        assert!(!o.status.success());
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(
            stderr.contains("--json") && stderr.contains(want),
            "{stderr}"
        );
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(!stdout.contains("streamed"), "the run went ahead: {stdout}");
    }
}

#[test]
fn a_map_file_given_as_a_log_is_named_and_its_bytes_not_echoed() {
    let dir = scratch("map-as-log");
    let map = demo_map(&dir);
    let e = refused(
        &[
            "map",
            "--input",
            s(&map),
            "--out",
            s(&dir.join("x.grovemap")),
        ],
        &["a grovemap map file, not a robot log", "grovemap info"],
    );
    assert!(!e.contains("\\u{") && !e.contains("\\0"), "{e}");
}

#[test]
fn an_empty_pedestrian_file_is_called_empty_without_format_advice() {
    let dir = scratch("empty-pedestrians");
    let empty = dir.join("people.txt");
    std::fs::write(&empty, "").unwrap();
    let e = refused(
        &[
            "simulate",
            "trial",
            "--pedestrians",
            s(&empty),
            "--out",
            s(&dir.join("out")),
        ],
        &["--pedestrians", "the file is empty"],
    );
    assert!(!e.contains("format explicitly"), "{e}");
}

#[test]
fn non_finite_log_options_are_refused_as_not_positive_finite_numbers() {
    let dir = scratch("inf-options");
    let log = scans(&dir);
    let out = dir.join("m.grovemap");
    for flag in ["--frame-rate", "--nominal-period", "--range-max"] {
        refused(
            &["map", "--input", s(&log), flag, "inf", "--out", s(&out)],
            &[flag, "a positive finite number"],
        );
    }
    refused(
        &[
            "slam",
            "--input",
            s(&log),
            "--range-max",
            "inf",
            "--out",
            s(&dir.join("o")),
        ],
        &["--range-max", "a positive finite number"],
    );
}

#[test]
fn export_prints_huge_gains_compactly() {
    let dir = scratch("huge-k");
    let map = demo_map(&dir);
    let stdout = grovemap_ok(&[
        "export",
        s(&map),
        "--k",
        "1e300",
        "--nav2-mask",
        s(&dir.join("mask")),
    ]);
    assert!(stdout.contains("1 + 1e300 sqrt(p)"), "{stdout}");
    assert!(!stdout.contains("000000000000"), "{stdout}");
}

#[test]
fn render_draws_the_trees_of_a_grove_toml() {
    let dir = scratch("render-grove-toml");
    let map = demo_map(&dir);
    let grove = dir.join("run.grove.toml");
    std::fs::write(&grove, "rows = 2\ntrees_per_row = 3\n").unwrap();
    let out = dir.join("fig.png");
    let stdout = grovemap_ok(&["render", s(&map), "--out", s(&out), "--trees", s(&grove)]);
    assert!(stdout.contains("drew 6 trees from --trees"), "{stdout}");
}

#[test]
fn slam_bounds_its_noise_and_refuses_zero_sightings_up_front() {
    let dir = scratch("slam-noise");
    let log = scans(&dir);
    for (flag, value, want) in [
        ("--add-odometry-noise", "1e9", "a fraction from 0 to 1"),
        ("--add-odometry-noise", "-0.1", "a fraction from 0 to 1"),
        ("--odometry-sd-rel", "1e9", "a fraction from 0 to 1"),
        ("--confirm-hits", "0", "at least once"),
    ] {
        let out = dir.join("out");
        let e = refused(
            &["slam", "--input", s(&log), flag, value, "--out", s(&out)],
            &[flag, want],
        );
        assert!(!e.contains("scans.csv"), "{e}");
        assert!(!out.exists(), "{flag} {value}: the run started");
    }
}

#[test]
fn slam_warns_that_bag_options_are_ignored_for_a_text_log() {
    let dir = scratch("bag-options-text-log");
    let log = scans(&dir);
    let o = grovemap(&[
        "slam",
        "--input",
        s(&log),
        "--topic",
        "/scan",
        "--tf-odometry",
        "odom,base_link",
        "--px-per-m",
        "0",
        "--out",
        s(&dir.join("out")),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("--topic applies to ROS 2 bags only")
            && stderr.contains("--tf-odometry applies to ROS 2 bags only"),
        "{stderr}"
    );
}

#[test]
fn query_with_nothing_to_ask_is_refused() {
    // It used to load the map, print the bandwidth and exit 0 with nothing on stdout.
    let dir = scratch("query-nothing");
    let pts = dir.join("p.csv");
    std::fs::write(&pts, "x,y\n1,1\n2,2\n1.5,1.2\n").unwrap();
    refused(
        &["query", "--points", s(&pts)],
        &["--at", "--queries", "--rect"],
    );
    let out = grovemap_ok(&["query", "--points", s(&pts), "--rect", "0,0,3,3"]);
    assert!(out.starts_with("x0,y0,x1,y1,probability\n"), "{out}");
}

#[test]
fn demo_and_soak_of_no_observations_are_refused() {
    // demo --observations 0 wrote an empty map and a blank picture, exit 0.
    let dir = scratch("zero-observations");
    let out = dir.join("demo");
    refused(
        &["demo", "--observations", "0", "--out", s(&out)],
        &["--observations must be at least 1"],
    );
    assert!(!out.exists(), "demo wrote {}", out.display());
    refused(
        &["soak", "--observations", "0"],
        &["--observations must be at least 1"],
    );
}

#[test]
fn render_color_max_saturates_the_peaks() {
    let dir = scratch("color-max");
    let map = demo_map(&dir);
    let (plain, top) = (dir.join("plain.png"), dir.join("top.png"));
    grovemap_ok(&["render", s(&map), "--out", s(&plain), "--width", "400"]);
    let out = grovemap_ok(&[
        "render",
        s(&map),
        "--out",
        s(&top),
        "--width",
        "400",
        "--color-max",
        "99.9%",
    ]);
    assert!(out.contains("colour scale 0 to "), "{out}");
    assert!(
        out.contains(" of the cells shown above it, in the top colour"),
        "{out}"
    );
    assert_picture(&top, 300);
    assert_ne!(std::fs::read(&plain).unwrap(), std::fs::read(&top).unwrap());
    // A typo is named before the map is read (here there is none).
    refused(
        &[
            "render",
            s(&dir.join("missing.grovemap")),
            "--out",
            s(&top),
            "--color-max",
            "99",
        ],
        &[],
    );
    refused(
        &[
            "render",
            s(&dir.join("missing.grovemap")),
            "--out",
            s(&top),
            "--color-max",
            "-1%",
        ],
        &["--color-max -1%: a percentile is a number above 0"],
    );
}
