//! End-to-end runs of the `grovemap` binary: outputs written, errors reported clearly.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use std::path::PathBuf;
use std::process::{Command, Output};

fn grovemap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_grovemap"))
        .args(args)
        .output()
        .expect("run grovemap")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grovemap-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn demo_writes_a_map_and_a_picture() {
    let out = scratch("demo");
    let o = grovemap(&[
        "demo",
        "--observations",
        "200000",
        "--quota",
        "2000",
        "--resolution",
        "0.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("stored 2000 (quota 2000)"), "{stdout}");
    let csv = std::fs::read_to_string(out.join("stored.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2001); // header + C rows
    let png = std::fs::read(out.join("density.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let map = std::fs::read(out.join("map.grovemap")).unwrap();
    assert_eq!(&map[..8], b"GROVEMAP");
    // Header, 14-byte records, the grove section (12-byte section header + 65 bytes of a
    // regular grove without missing trees or corrections), the grid section (12 + 32), CRC.
    assert_eq!(map.len(), 208 + 14 * 2000 + 12 + 65 + 12 + 32 + 4);
}

/// Runs a small demo into a fresh directory and returns the path of its map file.
fn demo_map(name: &str) -> PathBuf {
    let out = scratch(name);
    let o = grovemap(&[
        "demo",
        "--observations",
        "100000",
        "--quota",
        "1500",
        "--alpha",
        "0.9",
        "--resolution",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out.join("map.grovemap")
}

#[test]
fn info_describes_the_demos_map() {
    let map = demo_map("info");
    let o = grovemap(&["info", map.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    for want in [
        "stored: 1500 observations (quota 1500)",
        "policy: equal probability, alpha = 0.9",
        "offered: 100000 valid observations in 1000 periods; rejected as invalid: 0",
        "extent: x ",
        "memory: ",
        "bandwidth: fixed, hx = 0.3000 m, hy = 0.3000 m",
        "p: ",
        "grid: ",
        " cells of 1 m, x -3.000 .. ",
    ] {
        assert!(s.contains(want), "missing {want:?} in\n{s}");
    }
}

#[test]
fn query_reads_a_map_file() {
    let map = demo_map("query-map");
    let m = map.to_str().unwrap();
    let o = grovemap(&[
        "query",
        "--map",
        m,
        "--at",
        "21,26",
        "--rect",
        "-10,-10,70,70",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = s.lines().collect();
    assert_eq!(lines[0], "x,y,density_per_m2");
    let corridor: f64 = lines[1].rsplit(',').next().unwrap().parse().unwrap();
    assert!(corridor > 0.0, "{s}");
    let everything: f64 = lines[3].rsplit(',').next().unwrap().parse().unwrap();
    assert!((everything - 1.0).abs() < 1e-6, "{s}");
    // The map's bandwidth can be overridden; the store settings cannot be given with --map.
    let o = grovemap(&["query", "--map", m, "--bandwidth", "scott", "--at", "21,26"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = grovemap(&["query", "--map", m, "--quota", "10", "--at", "1,1"]);
    assert!(!o.status.success());
    // Exactly one of --map and --points.
    let o = grovemap(&["query", "--map", m, "--points", m, "--at", "1,1"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("cannot be used with"));
    let o = grovemap(&["query", "--at", "1,1"]);
    assert!(!o.status.success());
}

#[test]
fn a_damaged_map_file_is_a_clear_error() {
    let map = demo_map("damaged");
    let good = std::fs::read(&map).unwrap();
    let dir = map.parent().unwrap();
    let cases: [(&str, Vec<u8>, &str); 3] = [
        (
            "flipped.grovemap",
            {
                let mut b = good.clone();
                b[good.len() / 2] ^= 0x10;
                b
            },
            "corrupted map file",
        ),
        (
            "cut.grovemap",
            good[..good.len() - 100].to_vec(),
            "truncated map file: expected at least",
        ),
        (
            "png.grovemap",
            std::fs::read(dir.join("density.png")).unwrap(),
            "not a grovemap map file",
        ),
    ];
    for (name, bytes, want) in cases {
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        for args in [
            vec!["info", path.to_str().unwrap()],
            vec!["query", "--map", path.to_str().unwrap(), "--at", "1,1"],
        ] {
            let o = grovemap(&args);
            assert_eq!(o.status.code(), Some(1), "{args:?}");
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(err.contains(want) && err.contains(name), "{args:?}: {err}");
            assert!(o.stdout.is_empty(), "{args:?}");
        }
    }
}

#[test]
fn query_prints_densities_and_probabilities() {
    let dir = scratch("query");
    let pts = dir.join("pts.csv");
    let mut text = String::from("x,y,t\n");
    for i in 0..200 {
        text.push_str(&format!(
            "{},{},{}\n",
            10.0 + (i % 20) as f64 * 0.05,
            5.0 + (i / 20) as f64 * 0.05,
            i
        ));
    }
    std::fs::write(&pts, text).unwrap();
    let o = grovemap(&[
        "query",
        "--points",
        pts.to_str().unwrap(),
        "--bandwidth",
        "0.3,0.3",
        "--at",
        "10.5,5.2",
        "--at",
        "-40,40",
        "--rect",
        "0,0,20,20",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = s.lines().collect();
    assert_eq!(lines[0], "x,y,density_per_m2");
    let near: f64 = lines[1].rsplit(',').next().unwrap().parse().unwrap();
    let far: f64 = lines[2].rsplit(',').next().unwrap().parse().unwrap();
    assert!(near > 0.5 && far == 0.0, "{s}");
    let prob: f64 = lines[4].rsplit(',').next().unwrap().parse().unwrap();
    assert!((prob - 1.0).abs() < 1e-9, "{s}");
}

#[test]
fn bad_input_is_reported_with_file_and_line() {
    let dir = scratch("bad");
    let pts = dir.join("bad.csv");
    std::fs::write(&pts, "x,y\n1,2\n3,nan\n").unwrap();
    let o = grovemap(&["query", "--points", pts.to_str().unwrap(), "--at", "1,2"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.csv:3") && err.contains("finite"), "{err}");

    let o = grovemap(&["demo", "--quota", "0", "--out", dir.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("quota"), "{err}");

    let o = grovemap(&["demo", "--alpha", "-1", "--out", dir.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("alpha"));

    let missing = dir.join("missing.csv");
    let o = grovemap(&[
        "query",
        "--points",
        missing.to_str().unwrap(),
        "--at",
        "1,2",
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.csv"));
}

#[test]
fn soak_reports_flat_memory() {
    let o = grovemap(&["soak", "--observations", "3000000", "--quota", "10000"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("resident memory after the quota"), "{s}");
}

#[test]
fn render_and_export_a_demo_map() {
    let out = scratch("render");
    let o = grovemap(&[
        "demo",
        "--observations",
        "100000",
        "--quota",
        "1000",
        "--resolution",
        "0.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let map = out.join("map.grovemap");
    let png = out.join("fig.png");
    let o = grovemap(&[
        "render",
        map.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
        "--resolution",
        "0.25",
        "--overlay",
        "contours",
        "--bandwidth",
        "botev",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("Botev"));
    assert_eq!(&std::fs::read(&png).unwrap()[..4], b"\x89PNG");

    let mask = out.join("mask");
    let npy = out.join("grid.npy");
    let o = grovemap(&[
        "export",
        map.to_str().unwrap(),
        // No --resolution: the map's own grid (the demo's, 0.5 m cells).
        "--nav2-mask",
        mask.to_str().unwrap(),
        "--npy",
        npy.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let yaml = std::fs::read_to_string(mask.join("speed_mask.yaml")).unwrap();
    assert!(
        yaml.contains("mode: raw") && yaml.contains("resolution: 0.5"),
        "{yaml}"
    );
    let pgm = std::fs::read(mask.join("speed_mask.pgm")).unwrap();
    assert_eq!(&pgm[..3], b"P5\n");
    assert_eq!(&std::fs::read(&npy).unwrap()[..6], b"\x93NUMPY");

    // Nothing asked for is an error, and so is a bad bandwidth.
    let o = grovemap(&["export", map.to_str().unwrap()]);
    assert!(!o.status.success());
    let o = grovemap(&[
        "render",
        map.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
        "--bandwidth",
        "0,1",
    ]);
    assert!(!o.status.success());
}

#[test]
fn slam_names_the_missing_file() {
    let dir = scratch("slam-missing");
    let o = grovemap(&[
        "slam",
        "--data",
        dir.to_str().unwrap(),
        "--out",
        dir.join("out").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("DRS.txt"), "{err}");
}

#[test]
fn slam_on_victoria_park_writes_its_outputs() {
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/victoria-park");
    if !data.join("tree_detections.dat").exists() {
        eprintln!("SKIPPED: no Victoria Park dataset at {}", data.display());
        return;
    }
    let out = scratch("slam");
    let o = grovemap(&[
        "slam",
        "--dataset",
        "victoria-park",
        "--data",
        data.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--duration-s",
        "40",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("SLAM: RMS"), "{stdout}");
    for f in ["dr_trajectory.csv", "slam_trajectory.csv", "landmarks.csv"] {
        let text = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(text.lines().count() > 2, "{f}");
    }
    let report = std::fs::read_to_string(out.join("report.json")).unwrap();
    assert!(report.contains("\"rms_m\""), "{report}");
    let png = std::fs::read(out.join("tracks.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
}

/// A file of the shared data sets, or `None` (with a note) when they are not on this machine.
fn shared_data(rel: &str) -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(rel);
    if p.exists() {
        Some(p)
    } else {
        eprintln!(
            "skipped: {} is absent (the shared data sets are not here)",
            p.display()
        );
        None
    }
}

/// The first `n` lines of a file, written to `dir/name`.
fn head_lines(src: &std::path::Path, n: usize, dir: &std::path::Path, name: &str) -> PathBuf {
    let text = std::fs::read_to_string(src).unwrap();
    let head: String = text.lines().take(n).flat_map(|l| [l, "\n"]).collect();
    let p = dir.join(name);
    std::fs::write(&p, head).unwrap();
    p
}

/// The number after `key` in the output (e.g. "offered: " -> 12345).
fn number_after(text: &str, key: &str) -> u64 {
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

#[test]
fn map_from_the_intel_log_then_info_then_append() {
    let Some(intel) = shared_data("carmen-radish-corrected/intel-corrected.log") else {
        return;
    };
    let dir = scratch("map-intel");
    let log = head_lines(&intel, 3000, &dir, "intel-head.log");
    let out = dir.join("intel.grovemap");
    let o = grovemap(&[
        "map",
        "--input",
        log.to_str().unwrap(),
        "--quota",
        "2000",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("(carmen)"), "{stdout}");
    assert!(stdout.contains("no grove given"), "{stdout}");
    let scans = number_after(&stdout, "records: ");
    assert!(scans > 100, "{stdout}");
    let offered = number_after(&stdout, "offered: ");
    assert!(offered > 100 * 150, "{stdout}");
    assert!(stdout.contains("kept: 2000 (quota 2000)"), "{stdout}");

    let o = grovemap(&["info", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let info = String::from_utf8_lossy(&o.stdout);
    assert!(info.contains("stored: 2000 observations"), "{info}");
    assert_eq!(number_after(&info, "offered: "), offered, "{info}");

    // The same log again, appended: the store carries on and has seen everything twice.
    let o = grovemap(&[
        "map",
        "--input",
        log.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--append",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = grovemap(&["info", out.to_str().unwrap()]);
    let info = String::from_utf8_lossy(&o.stdout);
    assert_eq!(number_after(&info, "offered: "), 2 * offered, "{info}");
    assert!(info.contains("stored: 2000 observations"), "{info}");

    // --append cannot change the store's settings.
    let o = grovemap(&[
        "map",
        "--input",
        log.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--append",
        "--quota",
        "10",
    ]);
    assert!(!o.status.success());
}

#[test]
fn a_truncated_log_still_maps_its_good_part() {
    let Some(intel) = shared_data("carmen-radish-corrected/intel-corrected.log") else {
        return;
    };
    let dir = scratch("map-truncated");
    let bytes = std::fs::read(&intel).unwrap();
    // Cut in the middle of the 20th FLASER line.
    let text = String::from_utf8_lossy(&bytes);
    let flaser = text.match_indices("\nFLASER").nth(19).unwrap().0;
    let log = dir.join("cut.log");
    std::fs::write(&log, &bytes[..flaser + 300]).unwrap();
    let out = dir.join("cut.grovemap");
    let o = grovemap(&[
        "map",
        "--input",
        log.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(number_after(&stdout, "records: "), 19, "{stdout}");
    assert!(stdout.contains("lines skipped: 1 malformed"), "{stdout}");
    assert!(stderr.contains("cut.log:"), "{stderr}");
    assert!(stderr.contains("truncated FLASER line"), "{stderr}");
    assert!(out.exists());

    // In strict mode the same problem is an error, and the output is not touched.
    let strict_out = dir.join("strict.grovemap");
    let o = grovemap(&[
        "map",
        "--input",
        log.to_str().unwrap(),
        "--out",
        strict_out.to_str().unwrap(),
        "--strict",
    ]);
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("cut.log:") && stderr.contains("truncated FLASER"),
        "{stderr}"
    );
    assert!(!strict_out.exists());
}

#[test]
fn map_from_a_pedestrian_file() {
    let Some(obsmat) = shared_data("pedestrian-trajectories/eth_hotel/obsmat.txt") else {
        return;
    };
    let dir = scratch("map-people");
    let out = dir.join("people.grovemap");
    let o = grovemap(&[
        "map",
        "--input",
        obsmat.to_str().unwrap(),
        "--quota",
        "500",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("(pedestrians)"), "{stdout}");
    assert!(stdout.contains("6544 people"), "{stdout}");
    assert_eq!(number_after(&stdout, "offered: "), 6544, "{stdout}");
    let o = grovemap(&["info", out.to_str().unwrap()]);
    let info = String::from_utf8_lossy(&o.stdout);
    assert!(info.contains("stored: 500 observations"), "{info}");
}

#[test]
fn map_from_a_scans_csv_with_a_grove() {
    let dir = scratch("map-csv");
    // Two scans of three beams (right, ahead, left) from (0,0) facing +x: a tree 2 m ahead,
    // something 1 m to the left, a max-range reading to the right.
    let log = dir.join("scans.csv");
    std::fs::write(
        &log,
        "t,x,y,theta,angle_min,angle_increment,range_max,r0,r1,r2\n\
         0.0,0,0,0,-1.5707963,1.5707963,30,30,1.85,1.0\n\
         0.5,0,0,0,-1.5707963,1.5707963,30,nan,1.85,1.0\n\
         0.7,0,0,0,-1.5707963,1.5707963,30,1.0\n",
    )
    .unwrap();
    let trees = dir.join("trees.csv");
    std::fs::write(&trees, "x,y\n2,0\n").unwrap();
    let out = dir.join("csv.grovemap");
    let o = grovemap(&[
        "map",
        "--input",
        log.to_str().unwrap(),
        "--grove",
        trees.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("(csv)"), "{stdout}");
    assert!(
        stdout.contains("rejected as invalid 2 (NaN 1, infinite 0, zero 0, below min 0, at or above max range 1)"),
        "{stdout}"
    );
    assert!(
        stdout.contains("2 hits on trees (structure), 2 out of structure"),
        "{stdout}"
    );
    assert!(stdout.contains("1 wrong range count"), "{stdout}");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("scans.csv:4: the header names 3 ranges"),
        "{stderr}"
    );

    // The same with a regular grove in TOML: one row of trees along +x, 2 m apart, starting at
    // (2, 0); the map keeps the grove, and info says so.
    let toml = dir.join("grove.toml");
    std::fs::write(
        &toml,
        "rows = 1\ntrees_per_row = 3\nrow_spacing_m = 6.0\ntree_spacing_m = 2.0\norigin_m = [2.0, 0.0]\ntrunk_radius_m = 0.15\n",
    )
    .unwrap();
    let out2 = dir.join("toml.grovemap");
    let o = grovemap(&[
        "map",
        "--input",
        log.to_str().unwrap(),
        "--grove",
        toml.to_str().unwrap(),
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("2 hits on trees (structure), 2 out of structure"),
        "{stdout}"
    );
    let o = grovemap(&["info", out2.to_str().unwrap()]);
    let info = String::from_utf8_lossy(&o.stdout);
    assert!(info.contains("grove: regular, 1 rows x 3 places"), "{info}");
    // A grove file with a mistake is named in the error.
    std::fs::write(&toml, "rows = 1\n").unwrap();
    let o = grovemap(&[
        "map",
        "--input",
        log.to_str().unwrap(),
        "--grove",
        toml.to_str().unwrap(),
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("grove.toml"));
}

#[test]
fn map_from_a_db3_bag_equals_the_map_from_its_mcap_twin() {
    let bags = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../grovemap-io/tests/data/bags");
    let dir = scratch("map-db3");
    let mut maps = Vec::new();
    for (name, input) in [
        ("mcap", bags.join("scans.mcap")),
        ("dir", bags.join("db3/scans")),
        ("yaml", bags.join("db3/scans/metadata.yaml")),
        ("file", bags.join("db3/scans/scans.db3")),
    ] {
        let out = dir.join(format!("{name}.grovemap"));
        let o = grovemap(&[
            "map",
            "--input",
            input.to_str().unwrap(),
            "--seed",
            "3",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(stdout.contains("5 scans"), "{name}: {stdout}");
        maps.push(std::fs::read(&out).unwrap());
    }
    assert!(maps.iter().all(|m| *m == maps[0]));
    // A chosen topic that the bag lacks stops before the output is written.
    let out = dir.join("none.grovemap");
    let o = grovemap(&[
        "map",
        "--input",
        bags.join("db3/scans").to_str().unwrap(),
        "--topic",
        "/nope",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("topic /nope"), "{stderr}");
    assert!(!out.exists());
}

#[test]
fn map_errors_leave_the_output_alone() {
    let dir = scratch("map-errors");
    let out = dir.join("keep.grovemap");
    std::fs::write(&out, b"previous contents").unwrap();
    let o = grovemap(&[
        "map",
        "--input",
        dir.join("missing.log").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("missing.log"), "{stderr}");
    assert_eq!(std::fs::read(&out).unwrap(), b"previous contents");
    let o = grovemap(&[
        "map",
        "--input",
        out.to_str().unwrap(),
        "--format",
        "tape",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--format"));
}

#[test]
fn simulate_weeds_writes_the_report_maps_and_figures() {
    let out = scratch("simulate-weeds");
    let o = grovemap(&[
        "simulate",
        "weeds",
        "--rows",
        "3",
        "--trees-per-row",
        "4",
        "--grid",
        "64",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("1000 kept"), "{stdout}");
    let report = std::fs::read_to_string(out.join("report.json")).unwrap();
    for key in [
        "\"offered\"",
        "\"kept_percent\"",
        "\"bounded_vs_unbounded\"",
        "\"histogram\"",
        "\"seed\": 2018",
        "\"probability_ms\"",
    ] {
        assert!(report.contains(key), "{key} missing from {report}");
    }
    for f in [
        "weeds_unbounded.grovemap",
        "weeds_bounded.grovemap",
        "fig6a_unbounded.png",
        "fig6d_bounded_zoom.png",
        "fig12_timing.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
}

#[test]
fn simulate_workers_reports_the_casual_path_after_each_snapshot() {
    let out = scratch("simulate-workers");
    let o = grovemap(&[
        "simulate",
        "workers",
        "--rows",
        "3",
        "--trees-per-row",
        "4",
        "--laps",
        "2",
        "--quota",
        "2000",
        "--grid",
        "64",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("casual path relative density"), "{stdout}");
    assert!(out.join("fig8_lap1.png").is_file());
    assert!(out.join("fig8_lap2.png").is_file());
    let report = std::fs::read_to_string(out.join("report.json")).unwrap();
    assert_eq!(report.matches("\"ratio\"").count(), 2, "{report}");
}
