//! `grovemap map` on bad or unusual input: unusable logs leave the output alone, appends keep
//! the map's grove and looks, pedestrian periods are frames, grovemap's own CSV outputs load
//! (issues 3, 4, 5, 10, 12, 14 and 16 of the input review).

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

mod common;

use common::{grovemap, grovemap_ok, number_after};
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    common::scratch_dir("map-input", name)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Two scans of three beams from (0,0) facing +x: a tree 2 m ahead, something 1 m left.
const SCANS: &str = "t,x,y,theta,angle_min,angle_increment,range_max,r0,r1,r2\n\
                     0.0,0,0,0,-1.5707963,1.5707963,30,30,1.85,1.0\n\
                     0.5,0,0,0,-1.5707963,1.5707963,30,nan,1.85,1.0\n";

/// A map built from [`SCANS`] with a one-tree grove and looks; returns (dir, log, trees, map).
fn map_with_grove(name: &str) -> (PathBuf, PathBuf, PathBuf, PathBuf) {
    let dir = scratch(name);
    let log = dir.join("scans.csv");
    std::fs::write(&log, SCANS).unwrap();
    let trees = dir.join("trees.csv");
    std::fs::write(&trees, "x,y\n2,0\n").unwrap();
    let out = dir.join("m.grovemap");
    grovemap_ok(&[
        "map",
        "--input",
        s(&log),
        "--grove",
        s(&trees),
        "--slam",
        "false",
        "--out",
        s(&out),
    ]);
    (dir, log, trees, out)
}

#[test]
fn issue_3_unusable_input_fails_and_leaves_the_map_alone() {
    let (dir, _, _, out) = map_with_grove("unusable");
    let before = std::fs::read(&out).unwrap();
    let mut garbage: Vec<u8> = (0..3000u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    garbage[0] = b'F'; // not sniffed away: read as CARMEN below
    let cases: Vec<(&str, Vec<u8>, Option<&str>, &str)> = vec![
        ("empty.log", Vec::new(), None, "empty"),
        (
            "wrong.csv",
            b"a,b,c\n1,2,3\n".to_vec(),
            None,
            "has no column t, x, y, theta",
        ),
        ("rand.bin", garbage, Some("carmen"), "not a CARMEN log"),
        (
            "obsmat.txt",
            b"780 1 0 0 0 0 0 0\n786 1 0 0 0 0 0 0\n".to_vec(),
            Some("carmen"),
            "not a CARMEN log",
        ),
    ];
    for (name, bytes, format, want) in cases {
        let input = dir.join(name);
        std::fs::write(&input, bytes).unwrap();
        let mut args = vec!["map", "--input", s(&input), "--out", s(&out)];
        if let Some(f) = format {
            args.extend(["--format", f]);
        }
        let o = grovemap(&args);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{name}: succeeded");
        assert!(
            stderr.contains(name) && stderr.contains(want),
            "{name}: {stderr}"
        );
        assert!(stderr.lines().all(|l| l.len() < 400), "{name}: {stderr}");
        assert_eq!(
            std::fs::read(&out).unwrap(),
            before,
            "{name}: the map changed"
        );
    }
}

#[test]
fn issue_4_append_classifies_against_the_stored_grove() {
    let (dir, log, _, out) = map_with_grove("append-grove");
    let stdout = grovemap_ok(&[
        "map",
        "--input",
        s(&log),
        "--slam",
        "false",
        "--out",
        s(&out),
        "--append",
    ]);
    assert!(
        stdout.contains("2 hits on trees (structure), 2 out of structure"),
        "{stdout}"
    );
    assert!(!stdout.contains("no grove given"), "{stdout}");
    // A different grove is refused, and says how to go on; the map is left alone.
    let before = std::fs::read(&out).unwrap();
    let other = dir.join("other.csv");
    std::fs::write(&other, "x,y\n5,5\n6,6\n").unwrap();
    let o = grovemap(&[
        "map",
        "--input",
        s(&log),
        "--grove",
        s(&other),
        "--out",
        s(&out),
        "--append",
    ]);
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("differs from the grove stored") && stderr.contains("leave out --grove"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(&out).unwrap(), before);
    let info = grovemap_ok(&["info", s(&out)]);
    assert!(info.contains("grove"), "{info}");
}

#[test]
fn append_classifies_with_the_delta_the_map_was_built_with() {
    let dir = scratch("append-delta");
    // One hit 0.4 m beyond the bark of the tree at (2, 0) (radius 0.15) per scan: structure
    // under delta 0.5, out of structure under 0.3; and one hit far from it.
    let log = dir.join("scans.csv");
    std::fs::write(
        &log,
        "t,x,y,theta,angle_min,angle_increment,range_max,r0,r1,r2\n\
         0.0,0,0,0,-1.5707963,1.5707963,30,30,1.45,1.0\n\
         0.5,0,0,0,-1.5707963,1.5707963,30,30,1.45,1.0\n",
    )
    .unwrap();
    let trees = dir.join("trees.csv");
    std::fs::write(&trees, "x,y\n2,0\n").unwrap();
    let out = dir.join("m.grovemap");
    let map = |extra: &[&str]| {
        let mut args = vec![
            "map",
            "--input",
            s(&log),
            "--slam",
            "false",
            "--out",
            s(&out),
        ];
        args.extend(extra);
        grovemap(&args)
    };
    let stdout = |o: &std::process::Output| String::from_utf8_lossy(&o.stdout).into_owned();
    let o = map(&["--grove", s(&trees), "--delta", "0.5"]);
    assert!(o.status.success(), "{o:?}");
    assert!(
        stdout(&o).contains("2 hits on trees (structure), 2 out of structure"),
        "{}",
        stdout(&o)
    );
    let info = grovemap_ok(&["info", s(&out)]);
    assert!(
        info.contains("classifier: hits within delta 0.5 m"),
        "{info}"
    );
    // Appended without --delta: classified with the stored 0.5, not the default 0.3.
    let o = map(&["--append"]);
    assert!(
        o.status.success()
            && stdout(&o).contains("2 hits on trees (structure), 2 out of structure"),
        "{}",
        stdout(&o)
    );
    // Another delta is refused and the map left alone; the same one is taken.
    let before = std::fs::read(&out).unwrap();
    let o = map(&["--append", "--delta", "0.3"]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        stderr.contains("--delta 0.3 differs from the delta 0.5 m")
            && stderr.contains("leave out --delta"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(&out).unwrap(), before);
    assert!(map(&["--append", "--delta", "0.5"]).status.success());
    // A map that does not record its delta (an older grovemap's): --delta is needed, then kept.
    let mut old = grovemap_io::load_map(&out).unwrap();
    old.set_classifier(None);
    grovemap_io::save_map(&out, &old).unwrap();
    let info = grovemap_ok(&["info", s(&out)]);
    assert!(info.contains("classifier: delta not recorded"), "{info}");
    let o = map(&["--append"]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && stderr.contains("does not record the delta")
            && stderr.contains("give --delta"),
        "{stderr}"
    );
    let o = map(&["--append", "--delta", "0.3"]);
    assert!(
        o.status.success()
            && stdout(&o).contains("0 hits on trees (structure), 4 out of structure"),
        "{}",
        stdout(&o)
    );
    let info = grovemap_ok(&["info", s(&out)]);
    assert!(
        info.contains("classifier: hits within delta 0.3 m"),
        "{info}"
    );
    // Without a grove, --delta does nothing, and says so.
    let plain = dir.join("plain.grovemap");
    let o = grovemap(&[
        "map",
        "--input",
        s(&log),
        "--delta",
        "0.4",
        "--out",
        s(&plain),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("warning: --delta 0.4 has no effect"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn issue_5_append_no_looks_does_not_delete_the_looks() {
    let (_, log, _, out) = map_with_grove("append-looks");
    let before = std::fs::read(&out).unwrap();
    let o = grovemap(&[
        "map",
        "--input",
        s(&log),
        "--out",
        s(&out),
        "--append",
        "--no-looks",
    ]);
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("--no-looks") && stderr.contains("looks"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(&out).unwrap(), before);
}

#[test]
fn issue_10_a_time_beyond_range_is_a_named_bad_line() {
    let dir = scratch("time");
    let log = dir.join("scans.csv");
    std::fs::write(
        &log,
        format!("{SCANS}1e300,0,0,0,-1.5707963,1.5707963,30,30,1.85,1.0\n"),
    )
    .unwrap();
    let out = dir.join("m.grovemap");
    let o = grovemap(&["map", "--input", s(&log), "--out", s(&out)]);
    assert!(o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("scans.csv:4: t is 1e300"), "{stderr}");
    let info = grovemap_ok(&["info", s(&out)]);
    assert!(!info.contains("inf"), "{info}");
    let o = grovemap(&["map", "--input", s(&log), "--out", s(&out), "--strict"]);
    assert!(!o.status.success());
}

#[test]
fn issue_12_a_missing_file_names_the_os_error_once() {
    let dir = scratch("missing");
    let o = grovemap(&[
        "map",
        "--input",
        s(&dir.join("nonexist.log")),
        "--out",
        s(&dir.join("m.grovemap")),
    ]);
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("nonexist.log"), "{stderr}");
    assert_eq!(stderr.matches("os error 2").count(), 1, "{stderr}");
}

#[test]
fn issue_14_pedestrian_periods_are_frames_whatever_the_order() {
    let dir = scratch("people").join("eth_hotel");
    std::fs::create_dir_all(&dir).unwrap();
    // Sorted by track: person 1 in frames 0, 6, 12; person 2 in frames 0, 6.
    let obsmat = dir.join("obsmat.txt");
    std::fs::write(
        &obsmat,
        "0 1 1 0 1 0 0 0\n6 1 1.1 0 1 0 0 0\n12 1 1.2 0 1 0 0 0\n0 2 3 0 3 0 0 0\n6 2 3.1 0 3 0 0 0\n",
    )
    .unwrap();
    let out = dir.join("p.grovemap");
    let stdout = grovemap_ok(&["map", "--input", s(&obsmat), "--out", s(&out)]);
    assert!(
        stdout.contains("offered: 5 points in 3 periods"),
        "{stdout}"
    );
    assert!(stdout.contains("frame rate: 25 Hz"), "{stdout}");
    // --frame-rate on a laser log is said to be ignored.
    let log = dir.join("scans.csv");
    std::fs::write(&log, SCANS).unwrap();
    let o = grovemap(&[
        "map",
        "--input",
        s(&log),
        "--frame-rate",
        "10",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("--frame-rate applies to pedestrian files only"),
        "{stderr}"
    );
}

#[test]
fn issue_16_slam_outputs_load_as_trajectory_trees_and_grove() {
    let dir = scratch("slam-csv");
    let log = dir.join("scans.csv");
    std::fs::write(&log, SCANS).unwrap();
    // As `grovemap slam` writes them.
    let traj = dir.join("trajectory.csv");
    std::fs::write(
        &traj,
        "t,x,y,theta,odom_x,odom_y,odom_theta\n0,0,0,0,0,0,0\n0.5,0.1,0,0,0.1,0,0\n",
    )
    .unwrap();
    let trees = dir.join("trees.csv");
    std::fs::write(
        &trees,
        "id,origin,x,y,sd_x,sd_y,hits,prior_x,prior_y,is_tree\n0,prior,2,0,0.01,0.01,4,2,0,1\n1,mapped,8,8,0.1,0.1,2,,,0\n",
    )
    .unwrap();
    let out = dir.join("m.grovemap");
    let stdout = grovemap_ok(&[
        "map",
        "--input",
        s(&log),
        "--grove",
        s(&trees),
        "--slam",
        "false",
        "--out",
        s(&out),
    ]);
    assert!(stdout.contains("2 hits on trees"), "{stdout}");
    let png = dir.join("m.png");
    grovemap_ok(&[
        "render",
        s(&out),
        "--out",
        s(&png),
        "--resolution",
        "0.5",
        "--trajectory",
        s(&traj),
        "--trees",
        s(&trees),
    ]);
    assert!(png.exists());
}

/// A bag whose robot poses are only on `/tf`, as `odom_combined -> base_link` (a frame pair
/// the reader does not take by default): ten scans of three beams, 2 m, 4 m and 6 m, driving
/// along +x at 0.5 m/s.
fn tf_only_bag(dir: &Path) -> PathBuf {
    use grovemap::Pose2;
    use grovemap_io::rosbag::{BagTopics, BagWriter};
    let path = dir.join("tf.mcap");
    let file = std::fs::File::create(&path).unwrap();
    let mut w = BagWriter::new(file, BagTopics::default(), Pose2::new(0.0, 0.0, 0.0)).unwrap();
    for i in 0..10 {
        let t = 0.1 * f64::from(i);
        let pose = Pose2::new(0.5 * t, 0.0, 0.0);
        w.write_transform(t, "odom_combined", "base_link", pose)
            .unwrap();
        w.write_transform(
            t + 0.1,
            "odom_combined",
            "base_link",
            Pose2::new(0.5 * (t + 0.1), 0.0, 0.0),
        )
        .unwrap();
        let scan = common::three_beam_scan(&w, t + 0.05, [2.0, 4.0, 6.0]);
        w.write_scan(&scan, 0.1).unwrap();
    }
    w.finish().unwrap();
    path
}

#[test]
fn tf_odometry_and_range_max_work_end_to_end() {
    let dir = scratch("tf-odometry");
    let bag = tf_only_bag(&dir);
    let out = dir.join("m.grovemap");
    // Not named: no scan has a pose, and the error lists the transform to name.
    let o = grovemap(&["map", "--input", s(&bag), "--out", s(&out), "--no-looks"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("odom_combined"), "{err}");
    assert!(!out.exists());
    // Named: every scan is posed and all 30 returns are offered.
    let text = grovemap_ok(&[
        "map",
        "--input",
        s(&bag),
        "--tf-odometry",
        "odom_combined,base_link",
        "--quota",
        "inf",
        "--no-looks",
        "--out",
        s(&out),
    ]);
    assert_eq!(number_after(&text, "scans used: "), 10, "{text}");
    assert_eq!(number_after(&text, "offered: "), 30, "{text}");
}

#[test]
fn range_max_sets_a_carmen_flaser_scans_maximum() {
    // FLASER carries no maximum range: --range-max gives it, and readings at or above it are
    // no return (here the 6 m ones), where the default 49.9 m keeps them.
    let dir = scratch("range-max");
    let log = dir.join("run.log");
    let mut text = String::new();
    for i in 0..4 {
        let t = f64::from(i) * 0.1;
        text += &format!(
            "FLASER 3 2.0 4.0 6.0 {x} 0 0 {x} 0 0 {t} host {t}\n",
            x = 0.05 * t
        );
    }
    std::fs::write(&log, text).unwrap();
    let out = dir.join("m.grovemap");
    let map = |extra: &[&str]| {
        let mut args = vec!["map", "--input", s(&log), "--quota", "inf", "--no-looks"];
        args.extend_from_slice(extra);
        args.extend(["--out", s(&out)]);
        grovemap_ok(&args)
    };
    let text = map(&[]);
    assert_eq!(number_after(&text, "offered: "), 12, "{text}");
    let text = map(&["--range-max", "5"]);
    assert_eq!(number_after(&text, "offered: "), 8, "{text}");
    assert!(
        text.contains("no return: 4 at or above max range"),
        "{text}"
    );
}

#[test]
fn appending_a_log_that_starts_before_the_map_ends_is_warned_about() {
    let (dir, log, _, out) = map_with_grove("append-times");
    // The same log again: every hit would count twice, and the user is told.
    let o = grovemap(&["map", "--input", s(&log), "--out", s(&out), "--append"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("warning: the appended observations (0 .. 0.5 s) begin before")
            && stderr.contains("counts each of its hits twice"),
        "{stderr}"
    );
    // A later log appends without a word about times.
    let later = dir.join("later.csv");
    std::fs::write(
        &later,
        SCANS
            .replace("\n0.0,", "\n10.0,")
            .replace("\n0.5,", "\n10.5,"),
    )
    .unwrap();
    let o = grovemap(&["map", "--input", s(&later), "--out", s(&out), "--append"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        !String::from_utf8_lossy(&o.stderr).contains("begin before"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn a_scan_that_would_make_too_many_looks_is_mapped_without_them() {
    // One scan of a million beams at 30 m would make 30 million looks (more than one scan
    // may): its hits are mapped, its looks are not, and the rest of the log goes on.
    let dir = scratch("too-many-looks");
    let log = dir.join("scans.csv");
    let mut text = String::from("t,x,y,theta,angle_min,angle_increment,range_max\n");
    text.push_str("0,0,0,0,-1,0.5,30,1,1,1,1,1\n");
    text.push_str("0.1,0,0,0,-1,0.000001,30");
    for _ in 0..1_000_000 {
        text.push_str(",29");
    }
    text.push('\n');
    text.push_str("0.2,0,0,0,-1,0.5,30,1,1,1,1,1\n");
    std::fs::write(&log, text).unwrap();
    let out = dir.join("m.grovemap");
    let o = grovemap(&["map", "--input", s(&log), "--out", s(&out)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("warning: 1 scans recorded no looks (their hits are mapped)")
            && stderr.contains("scans.csv:3: "),
        "{stderr}"
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(number_after(&stdout, "scans used: "), 3, "{stdout}");
}

#[test]
fn flags_for_other_logs_and_a_rule_without_spread_are_warned_about() {
    let dir = scratch("ignored-flags");
    // Every hit at one place: Scott's rule has no spread to work from.
    let log = dir.join("same.csv");
    let mut text = String::from("t,x,y,theta,angle_min,angle_increment,range_max,r0\n");
    for k in 0..30 {
        text.push_str(&format!("{},0,0,0,0,0.1,30,2\n", f64::from(k) * 0.1));
    }
    std::fs::write(&log, text).unwrap();
    let out = dir.join("m.grovemap");
    let o = grovemap(&[
        "map",
        "--input",
        s(&log),
        "--out",
        s(&out),
        "--bandwidth",
        "scott",
        "--topic",
        "/scan",
        "--tf-odometry",
        "odom,base_link",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    for want in [
        "warning: --topic applies to ROS 2 bags only",
        "warning: --tf-odometry applies to ROS 2 bags only",
        "need --bandwidth HX,HY",
    ] {
        assert!(stderr.contains(want), "{want}: {stderr}");
    }
}
