//! End-to-end runs of the `grovemap` binary: outputs written, errors reported clearly.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

mod common;

use common::{grovemap, grovemap_ok, number_after, refused, shared_data};
use std::path::PathBuf;
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    common::scratch_dir("cli", name)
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
    common::assert_picture(&out.join("density.png"), 200);
    let map = std::fs::read(out.join("map.grovemap")).unwrap();
    assert_eq!(&map[..8], b"GROVEMAP");
    // Header, 22-byte records, the grove section (12-byte section header + 65 bytes of a
    // regular grove without missing trees or corrections), the grid section (12 + 32), CRC.
    assert_eq!(map.len(), 208 + 22 * 2000 + 12 + 65 + 12 + 32 + 4);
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
        "policy: forgetting, alpha = 0.9 (newer observations more likely kept)",
        "offered: 100000 valid observations in 1000 periods; rejected as invalid: 0",
        "extent: x ",
        "memory: ",
        "index packed (one sorted vector), ",
        " live cells)",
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
    refused(
        &["query", "--map", m, "--points", m, "--at", "1,1"],
        &["cannot be used with"],
    );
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

    refused(
        &["demo", "--alpha", "-1", "--out", dir.to_str().unwrap()],
        &["alpha"],
    );

    let missing = dir.join("missing.csv");
    refused(
        &[
            "query",
            "--points",
            missing.to_str().unwrap(),
            "--at",
            "1,2",
        ],
        &["missing.csv"],
    );
}

#[test]
fn soak_reports_flat_memory() {
    let dir = scratch("soak");
    let json = dir.join("soak.json");
    let o = grovemap(&[
        "soak",
        "--observations",
        "3000000",
        "--quota",
        "10000",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("resident memory after the quota"), "{s}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let int = |k: &str| r[k].as_u64().unwrap_or_else(|| panic!("{k} in {r}"));
    assert_eq!(int("stored"), 10_000, "{r}");
    assert_eq!(int("observations"), 3_000_000, "{r}");
    // Flat: after the quota the process's resident memory moves by less than the store's own
    // size. A store that kept growing (even 1 byte per observation offered) would add about
    // 3 MB over the run, thirty times that.
    let store = int("store_memory_bytes");
    let spread = int("rss_after_quota_max_bytes") - int("rss_after_quota_min_bytes");
    assert!(
        int("samples_after_quota") > 100 && spread < store,
        "resident memory after the quota spread over {spread} bytes (store {store}): {r}"
    );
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
    common::assert_picture(&png, 200);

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

    // The stored points come back out of the map file exactly as the demo wrote them when it
    // saved the store (version-2 map files keep every coordinate's bits).
    let points = out.join("exported.csv");
    let said = common::grovemap_ok(&[
        "export",
        map.to_str().unwrap(),
        "--points",
        points.to_str().unwrap(),
    ]);
    assert!(said.contains("1000 stored observations"), "{said}");
    assert_eq!(
        std::fs::read(&points).unwrap(),
        std::fs::read(out.join("stored.csv")).unwrap()
    );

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
    let Some(data) = shared_data("victoria-park/tree_detections.dat") else {
        return;
    };
    let data = data.parent().unwrap().to_path_buf();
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
    common::assert_picture(&out.join("tracks.png"), 200);
}

/// The first `n` lines of a file, written to `dir/name`.
fn head_lines(src: &std::path::Path, n: usize, dir: &std::path::Path, name: &str) -> PathBuf {
    let text = std::fs::read_to_string(src).unwrap();
    let head: String = text.lines().take(n).flat_map(|l| [l, "\n"]).collect();
    let p = dir.join(name);
    std::fs::write(&p, head).unwrap();
    p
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
    // something 1 m to the left, a max-range reading to the right; then a scan with nothing in
    // range to the right and something too close to measure ahead (REP 117's +inf and -inf).
    let log = dir.join("scans.csv");
    std::fs::write(
        &log,
        "t,x,y,theta,angle_min,angle_increment,range_max,r0,r1,r2\n\
         0.0,0,0,0,-1.5707963,1.5707963,30,30,1.85,1.0\n\
         0.5,0,0,0,-1.5707963,1.5707963,30,nan,1.85,1.0\n\
         0.6,0,0,0,-1.5707963,1.5707963,30,inf,-inf,1.0\n\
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
        stdout.contains("dropped 4 (no return: 1 at or above max range, 1 +inf; invalid: 1 NaN, 0 zero, 1 below min or -inf)"),
        "{stdout}"
    );
    assert!(
        stdout.contains("2 hits on trees (structure), 3 out of structure"),
        "{stdout}"
    );
    assert!(stdout.contains("1 wrong range count"), "{stdout}");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("scans.csv:5: the header names 3 ranges"),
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
        stdout.contains("2 hits on trees (structure), 3 out of structure"),
        "{stdout}"
    );
    let o = grovemap(&["info", out2.to_str().unwrap()]);
    let info = String::from_utf8_lossy(&o.stdout);
    assert!(info.contains("grove: regular, 1 rows x 3 places"), "{info}");
    // A grove file with a mistake is named in the error.
    std::fs::write(&toml, "rows = 1\n").unwrap();
    refused(
        &[
            "map",
            "--input",
            log.to_str().unwrap(),
            "--grove",
            toml.to_str().unwrap(),
            "--out",
            out2.to_str().unwrap(),
        ],
        &["grove.toml"],
    );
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
    refused(
        &[
            "map",
            "--input",
            out.to_str().unwrap(),
            "--format",
            "tape",
            "--out",
            out.to_str().unwrap(),
        ],
        &["--format"],
    );
}

#[test]
fn simulate_weeds_writes_the_report_maps_and_figures() {
    let out = scratch("simulate-weeds");
    let bag = out.join("run.mcap");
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
        "--bag",
        bag.to_str().unwrap(),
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
    ] {
        assert!(report.contains(key), "{key} missing from {report}");
    }
    let timing = std::fs::read_to_string(out.join("timing.json")).unwrap();
    assert!(timing.contains("\"probability_ms\""), "{timing}");
    for f in [
        "weeds_unbounded.grovemap",
        "weeds_bounded.grovemap",
        "fig6a_unbounded.png",
        "fig6d_bounded_zoom.png",
        "fig12_timing.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }

    // The run's bag, mapped again by `grovemap map` from the grove written beside it (with
    // the simulation's delta): the same scans, and the same out-of-structure hits as the run
    // offered its stores (SLAM runs again on the bag's odometry, so allow 0.1 %).
    let grove = out.join("run.grove.toml");
    assert!(stdout.contains("run.mcap (ROS 2 bag: "), "{stdout}");
    let scans = number_after(&stdout, "run: ");
    let offered: serde_json::Value = serde_json::from_str(&report).unwrap();
    let offered = offered["observations"]["offered"].as_u64().unwrap();
    let mapped = out.join("from_bag.grovemap");
    let m = grovemap(&[
        "map",
        "--input",
        bag.to_str().unwrap(),
        "--grove",
        grove.to_str().unwrap(),
        "--delta",
        "0.5",
        "--quota",
        "inf",
        "--no-looks",
        "--out",
        mapped.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&m.stdout);
    assert!(m.status.success(), "{}", String::from_utf8_lossy(&m.stderr));
    assert_eq!(number_after(&text, "records: "), scans, "{text}");
    assert!(
        text.contains(&format!(
            "/ground_truth/pose (geometry_msgs/msg/PoseStamped) {scans}"
        )),
        "{text}"
    );
    let classified = text
        .lines()
        .find_map(|l| l.strip_prefix("classified: "))
        .and_then(|l| l.split(", ").nth(1))
        .and_then(|l| l.split(' ').next())
        .and_then(|n| n.parse::<u64>().ok())
        .unwrap_or_else(|| panic!("no classified line in {text}"));
    let diff = classified.abs_diff(offered) as f64 / offered as f64;
    assert!(
        diff <= 1e-3,
        "{classified} from the bag against {offered} offered in the run"
    );

    // SLAM on the bag, scored against the true sensor poses written beside it: every scan
    // matched, and SLAM well ahead of dead reckoning (the run's own SLAM: 0.06 m against
    // 1.17 m; the 2 % odometry biases alone put dead reckoning over a metre off).
    let truth = out.join("run.truth.csv");
    let slam_out = out.join("slam");
    let o = grovemap(&[
        "slam",
        "--input",
        bag.to_str().unwrap(),
        "--grove",
        grove.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
        "--px-per-m",
        "0",
        "--out",
        slam_out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(slam_out.join("summary.json")).unwrap())
            .unwrap();
    let t = &summary["truth"];
    assert_eq!(t["matched"].as_u64(), Some(scans), "{summary}");
    let (dr, sl) = (
        t["ate_dead_reckoning_rms_m"].as_f64().unwrap(),
        t["ate_slam_rms_m"].as_f64().unwrap(),
    );
    assert!(
        dr > 0.5 && sl < 0.25 && sl * 4.0 < dr,
        "dead reckoning {dr} m, SLAM {sl} m"
    );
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
    common::assert_picture(&out.join("fig8_lap1.png"), 200);
    common::assert_picture(&out.join("fig8_lap2.png"), 200);
    let report = std::fs::read_to_string(out.join("report.json")).unwrap();
    assert_eq!(report.matches("\"ratio\"").count(), 2, "{report}");
}

#[test]
fn simulate_trial_writes_the_report_series_and_figures() {
    let out = scratch("simulate-trial");
    let o = grovemap(&[
        "simulate",
        "trial",
        "--duration-s",
        "15",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("collisions: "), "{stdout}");
    for f in [
        "report.json",
        "timing.json",
        "series.csv",
        "fig11_speed.png",
        "fig10_map.png",
        "fig12_timing.png",
        "trial.grovemap",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // Fig. 12 of the trial, as in the paper: Algorithm 2 timed as the probability and the
    // controller, per 10 s of simulated time, with the store's size.
    let timing: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("timing.json")).unwrap()).unwrap();
    let stages: Vec<&str> = timing["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["stage"].as_str().unwrap())
        .collect();
    assert!(stages.contains(&"probability computation"), "{stages:?}");
    assert!(stages.contains(&"controller"), "{stages:?}");
    assert_eq!(timing["scans"], 150);
    let series = &timing["series"];
    let bins = series["t_s"].as_array().unwrap().len();
    assert_eq!(bins, 2, "{series}"); // 15 s in bins of 10 s: the last one short
    for key in ["probability_ms", "controller_ms", "stored"] {
        assert_eq!(series[key].as_array().unwrap().len(), bins, "{key}");
    }
    assert!(
        series["controller_ms"][0].as_f64().unwrap() > 0.0,
        "{series}"
    );
    assert!(stdout.contains("controller "), "{stdout}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["parameters"]["seed"], 2018);
    assert_eq!(report["parameters"]["person"]["kind"], "scripted");
    assert_eq!(report["results"]["control_periods"], 150);
    assert!(report["results"]["collisions"].is_u64());
    assert!(report["results"]["zones_whole_run"]["stool"]["mean_speed_mps"].is_f64());
    let csv = std::fs::read_to_string(out.join("series.csv")).unwrap();
    assert_eq!(csv.lines().count(), 151); // header + one row per 0.1 s control period

    // With --bag the same run is recorded, the walker's true position included, and the run
    // is the same (the recorder only reads).
    let bag = out.join("trial.mcap");
    let again = out.join("again");
    let o = grovemap(&[
        "simulate",
        "trial",
        "--duration-s",
        "15",
        "--out",
        again.to_str().unwrap(),
        "--bag",
        bag.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(again.join("series.csv")).unwrap(),
        csv
    );
    let mapped = out.join("from_bag.grovemap");
    let text = grovemap_ok(&[
        "map",
        "--input",
        bag.to_str().unwrap(),
        "--no-looks",
        "--out",
        mapped.to_str().unwrap(),
    ]);
    for topic in [
        "/ground_truth/pose (geometry_msgs/msg/PoseStamped) 150",
        "/person/ground_truth (geometry_msgs/msg/PoseStamped) 150",
    ] {
        assert!(text.contains(topic), "{topic} not in {text}");
    }
    assert!(text.contains("records: 150 scans, 150 odometry"), "{text}");
}

#[test]
fn simulate_trial_takes_a_recorded_pedestrian() {
    let out = scratch("simulate-trial-people");
    // An ETH/UCY obsmat file: person 3 walks 6 m, person 5 stands still.
    let mut obsmat = String::new();
    for k in 0..20 {
        let frame = 10 * k;
        obsmat.push_str(&format!(
            "{frame} 3 {:.2} 0 1.0 0 0 0\n",
            0.3 * f64::from(k)
        ));
        obsmat.push_str(&format!("{frame} 5 2.0 0 2.0 0 0 0\n"));
    }
    let file = out.join("obsmat.txt");
    std::fs::write(&file, obsmat).unwrap();
    let o = grovemap(&[
        "simulate",
        "trial",
        "--duration-s",
        "5",
        "--pedestrians",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["parameters"]["person"]["kind"], "recorded");
    assert_eq!(report["parameters"]["person"]["person_id"], 3);
    // A file with nobody who moves is an error that names it.
    std::fs::write(&file, "0 5 2.0 0 2.0 0 0 0\n10 5 2.0 0 2.0 0 0 0\n").unwrap();
    refused(
        &[
            "simulate",
            "trial",
            "--duration-s",
            "5",
            "--pedestrians",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &["obsmat.txt"],
    );
}

/// A scans CSV of a robot driving down the corridor between two rows of trees (y = 0 and
/// y = 6, every 4 m), the ranges ray-cast from the true pose, the pose field from odometry
/// that reads 3 % long and turns 0.002 rad left per scan; and the trees as a CSV, each off by
/// up to 0.1 m. Returns (log, trees, the true final position, the odometry's final position).
fn corridor_log(dir: &std::path::Path) -> (PathBuf, PathBuf, (f64, f64), (f64, f64)) {
    use std::fmt::Write as _;
    let trees: Vec<(f64, f64)> = (0..=10)
        .flat_map(|k| [(4.0 * k as f64, 0.0), (4.0 * k as f64, 6.0)])
        .collect();
    let (n_beams, inc) = (181, std::f64::consts::PI / 180.0);
    let mut log = String::from("t,x,y,theta,angle_min,angle_increment,range_max\n");
    let (mut ox, mut oy, mut oth) = (2.0f64, 3.0f64, 0.0f64);
    let mut truth = (2.0, 3.0);
    for k in 0..72 {
        let (tx, ty) = (2.0 + 0.5 * k as f64, 3.0);
        truth = (tx, ty);
        if k > 0 {
            ox += 0.515 * oth.cos();
            oy += 0.515 * oth.sin();
            oth += 0.002;
        }
        write!(
            log,
            "{},{ox},{oy},{oth},{},{inc},20",
            0.1 * k as f64,
            -std::f64::consts::FRAC_PI_2
        )
        .unwrap();
        for b in 0..n_beams {
            let a = -std::f64::consts::FRAC_PI_2 + b as f64 * inc;
            let (ux, uy) = (a.cos(), a.sin());
            let mut best = f64::INFINITY;
            for &(cx, cy) in &trees {
                let (px, py) = (cx - tx, cy - ty);
                let along = px * ux + py * uy;
                let disc = along * along - (px * px + py * py - 0.15 * 0.15);
                if disc >= 0.0 && along - disc.sqrt() > 0.0 {
                    best = best.min(along - disc.sqrt());
                }
            }
            if best < 20.0 {
                write!(log, ",{best:.4}").unwrap();
            } else {
                log.push_str(",inf");
            }
        }
        log.push('\n');
    }
    let log_path = dir.join("corridor.csv");
    std::fs::write(&log_path, log).unwrap();
    let mut csv = String::from("x,y\n");
    for (i, &(x, y)) in trees.iter().enumerate() {
        let e = 0.1 * ((i as f64) * 1.7).sin();
        writeln!(csv, "{},{}", x + e, y - 0.5 * e).unwrap();
    }
    let trees_path = dir.join("trees.csv");
    std::fs::write(&trees_path, csv).unwrap();
    (log_path, trees_path, truth, (ox, oy))
}

#[test]
fn slam_on_a_scans_csv_writes_trajectory_trees_figure_and_summary() {
    let dir = scratch("slam-input");
    let (log, trees, truth, odom) = corridor_log(&dir);
    let out = dir.join("out");
    let o = grovemap(&[
        "slam",
        "--input",
        log.to_str().unwrap(),
        "--grove",
        trees.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("72 scans used"), "{stdout}");
    assert!(stdout.contains("trunk detections"), "{stdout}");

    let traj = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let rows: Vec<Vec<f64>> = traj
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 72);
    assert!(rows.iter().all(|r| r.len() == 7));
    let last = rows.last().unwrap();
    // The last odometry column is the log's own pose.
    assert!((last[4] - odom.0).abs() < 1e-6 && (last[5] - odom.1).abs() < 1e-6);
    let err = |x: f64, y: f64| (x - truth.0).hypot(y - truth.1);
    let (slam_err, odom_err) = (err(last[1], last[2]), err(last[4], last[5]));
    // Odometry is off by about 1 m in x (3 % of 35.5 m) and 2.5 m in y (the heading drift);
    // the trees are known to 0.1 m and seen every scan.
    assert!(odom_err > 2.0, "{odom_err}");
    assert!(slam_err < 0.3, "SLAM {slam_err} m, odometry {odom_err} m");

    let trees_csv = std::fs::read_to_string(out.join("trees.csv")).unwrap();
    let lines: Vec<&str> = trees_csv.lines().collect();
    assert_eq!(
        lines[0],
        "id,origin,x,y,sd_x,sd_y,hits,prior_x,prior_y,is_tree"
    );
    assert!(lines.len() >= 23, "{trees_csv}"); // 22 prior trees, perhaps a mapped one
    for l in &lines[1..] {
        let f: Vec<&str> = l.split(',').collect();
        assert_eq!(f.len(), 10, "{l}");
        assert_eq!(f[9], "1", "{l}"); // with a grove every landmark is a tree
        for v in [f[2], f[3], f[4], f[5]] {
            v.parse::<f64>().unwrap();
        }
    }
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    let field = |k: &str| -> f64 {
        let at = summary.find(&format!("\"{k}\": ")).unwrap() + k.len() + 4;
        let rest = &summary[at..];
        rest[..rest.find([',', '\n']).unwrap()]
            .trim()
            .parse()
            .unwrap()
    };
    assert_eq!(field("scans_used"), 72.0);
    assert!(field("associations") > 72.0, "{summary}");
    assert!(field("detections") >= field("associations"));
    assert_eq!(field("prior_trees"), 22.0);
    common::assert_picture(&out.join("slam.png"), 200);

    // --input without --grove maps the trunks it finds on the raw scans (issue 4); the same
    // outputs, and the summary says so.
    let no_prior = dir.join("no-prior");
    let o = grovemap(&[
        "slam",
        "--input",
        log.to_str().unwrap(),
        "--out",
        no_prior.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("no prior map:"));
    let summary = std::fs::read_to_string(no_prior.join("summary.json")).unwrap();
    assert!(summary.contains("\"prior\": \"none\""), "{summary}");
    assert!(summary.contains("\"prior_trees\": 0"), "{summary}");
    for f in ["trajectory.csv", "trees.csv", "slam.png"] {
        assert!(no_prior.join(f).exists(), "{f}");
    }
    // A bad --min-beams is refused by name.
    refused(
        &[
            "slam",
            "--input",
            log.to_str().unwrap(),
            "--min-beams",
            "1",
            "--out",
            no_prior.to_str().unwrap(),
        ],
        &["--min-beams"],
    );
}

#[test]
fn map_runs_slam_with_a_grove_unless_told_not_to() {
    let dir = scratch("map-slam");
    let (log, trees, _, _) = corridor_log(&dir);
    let run = |extra: &[&str], name: &str| {
        let out = dir.join(name);
        let mut args = vec![
            "map",
            "--input",
            log.to_str().unwrap(),
            "--grove",
            trees.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = grovemap(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    // Every return hits a tree. With SLAM the drifting odometry is corrected and almost all
    // stay on their trees; with the log's poses the drift (up to 2.5 m) puts many of them
    // between the trees, as out-of-structure points.
    let with = run(&[], "with.grovemap");
    let without = run(&["--slam", "false"], "without.grovemap");
    assert!(with.contains("SLAM from the grove"), "{with}");
    assert!(without.contains("SLAM off"), "{without}");
    let out_of_structure = |s: &str| -> u64 {
        let at = s.find("hits on trees (structure), ").unwrap() + 27;
        s[at..].split(' ').next().unwrap().parse().unwrap()
    };
    let (w, wo) = (out_of_structure(&with), out_of_structure(&without));
    assert!(w * 10 < wo, "with SLAM {w}, without {wo}");
}

#[test]
fn simulate_slam_reports_trajectory_tree_and_classification_errors() {
    let out = scratch("simulate-slam");
    let o = grovemap(&[
        "simulate",
        "slam",
        "--rows",
        "3",
        "--trees-per-row",
        "4",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("ATE dead reckoning: RMS"), "{stdout}");
    assert!(stdout.contains("misclassified (slam)"), "{stdout}");
    let report = std::fs::read_to_string(out.join("report.json")).unwrap();
    for key in [
        "\"ate\"",
        "\"dead_reckoning\"",
        "\"tree_error\"",
        "\"nominal_rms_m\"",
        "\"misclassification\"",
        "\"objects_as_trees_share\"",
        "\"trees_as_objects_share\"",
        "\"seed\": 2018",
    ] {
        assert!(report.contains(key), "{key} missing from {report}");
    }
    let traj = std::fs::read_to_string(out.join("trajectories.csv")).unwrap();
    assert!(traj.lines().count() > 100);
    let trees = std::fs::read_to_string(out.join("trees.csv")).unwrap();
    assert_eq!(trees.lines().count(), 1 + 12);
    for f in ["slam.png", "tracks.png"] {
        common::assert_picture(&out.join(f), 200);
    }
}

#[test]
fn a_map_with_looks_has_presence_and_unknown_layers() {
    let dir = scratch("looks");
    // 40 scans of 5 beams from (0,0) facing +x: something 3 m ahead in every other scan,
    // nothing within the 10 m range otherwise.
    let mut csv = String::from("t,x,y,theta,angle_min,angle_increment,range_max,r0,r1,r2,r3,r4\n");
    for k in 0..40 {
        let r = if k % 2 == 0 { "3" } else { "10" };
        csv.push_str(&format!(
            "{},0,0,0,-0.2,0.1,10,{r},{r},{r},{r},{r}\n",
            0.1 * f64::from(k)
        ));
    }
    let log = dir.join("scans.csv");
    std::fs::write(&log, csv).unwrap();
    let out = dir.join("looks.grovemap");
    let o = grovemap(&[
        "map",
        "--input",
        log.to_str().unwrap(),
        "--looks-quota",
        "5000",
        "--looks-per-m",
        "5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("looks (observation effort)"), "{stdout}");
    let m = out.to_str().unwrap();
    let o = grovemap(&["info", m]);
    let info = String::from_utf8_lossy(&o.stdout);
    let looks = info
        .lines()
        .find(|l| l.starts_with("looks (observation effort): "))
        .unwrap_or_else(|| panic!("no looks line in {info}"));
    // The looks' own memory, beside the hits' "memory:" line.
    assert!(
        looks.contains("; memory ") && looks.ends_with(" once loaded"),
        "{looks}"
    );
    // Under --half-life-s the store of looks forgets on the hits' time scale too: presence is
    // the ratio of the two densities.
    let timed = dir.join("looks-half-life.grovemap");
    let o = grovemap(&[
        "map",
        "--input",
        log.to_str().unwrap(),
        "--half-life-s",
        "2",
        "--looks-quota",
        "5000",
        "--out",
        timed.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = grovemap(&["info", timed.to_str().unwrap()]);
    let info = String::from_utf8_lossy(&o.stdout);
    assert!(info.contains("policy: half-life 2 s"), "{info}");
    assert!(info.contains("(quota 5000, half-life 2 s)"), "{info}");
    let o = grovemap(&[
        "query", "--map", m, "--layer", "presence", "--at", "3,0", "--at", "50,50",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let q = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = q.lines().collect();
    assert!(lines[0].starts_with("x,y,presence"), "{q}");
    let v: f64 = lines[1].split(',').nth(2).unwrap().parse().unwrap();
    assert!(v > 0.0 && v < 1.0, "{q}");
    assert!(lines[2].starts_with("50,50,unknown"), "{q}");

    let png = dir.join("presence.png");
    let o = grovemap(&[
        "render",
        m,
        "--layer",
        "presence",
        "--resolution",
        "0.5",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("presence layer"));
    common::assert_picture(&png, 200);

    // The Nav2 mask gives unknown cells the most cautious limit (that of p = 1: with k = 2,
    // 100 / 3 = 33 %), not "free" (0), and never -1 (255), which the Speed Filter refuses;
    // --unknown-percent sets it.
    let mask = dir.join("mask");
    let export = |extra: &[&str]| {
        let mut args = vec![
            "export",
            m,
            "--layer",
            "presence",
            "--resolution",
            "0.5",
            "--extent",
            "-5,-15,25,15",
            "--nav2-mask",
            mask.to_str().unwrap(),
        ];
        args.extend(extra);
        grovemap(&args)
    };
    let o = export(&[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("mask value 33 (--unknown-percent)"),
        "{stdout}"
    );
    assert!(
        stdout.contains("type: 1 (percent), base: 0.0, multiplier: 1.0"),
        "{stdout}"
    );
    let pgm = std::fs::read(mask.join("speed_mask.pgm")).unwrap();
    assert!(pgm.ends_with(&[33]), "the corner (25, -15) is unknown");
    assert!(!pgm[15..].contains(&255), "no unknown (-1) cell");
    assert!(export(&["--unknown-percent", "0"]).status.success());
    let free = std::fs::read(mask.join("speed_mask.pgm")).unwrap();
    assert!(free.ends_with(&[0]));
    assert!(!export(&["--unknown-percent", "101"]).status.success());
    let pgm = std::fs::read(mask.join("speed_mask.pgm")).unwrap();
    assert!(
        pgm.iter().skip(15).any(|&b| b > 0 && b <= 100),
        "a speed limit near the object"
    );
    let o = grovemap(&[
        "export",
        m,
        "--layer",
        "effort",
        "--nav2-mask",
        mask.to_str().unwrap(),
    ]);
    assert!(!o.status.success());

    // A map without looks has only the hits layer, and says so.
    let o = grovemap(&[
        "map",
        "--input",
        log.to_str().unwrap(),
        "--no-looks",
        "--out",
        dir.join("plain.grovemap").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    refused(
        &[
            "query",
            "--map",
            dir.join("plain.grovemap").to_str().unwrap(),
            "--layer",
            "presence",
            "--at",
            "3,0",
        ],
        &["no observation effort"],
    );
}

#[test]
fn simulate_coverage_writes_its_report_and_figure() {
    let dir = scratch("coverage");
    let bag = dir.join("run.mcap");
    let o = grovemap(&[
        "simulate",
        "coverage",
        "--corridor-length",
        "8",
        "--resolution",
        "0.25",
        "--bag",
        bag.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = std::fs::read_to_string(dir.join("report.json")).unwrap();
    for key in [
        "\"ratio_busy_over_quiet\"",
        "\"presence_scaled_relative_error\"",
        "\"hit_density_scale\"",
    ] {
        assert!(report.contains(key), "{key} missing: {report}");
    }
    common::assert_picture(&dir.join("coverage.png"), 200);
    let map = grovemap_io::load_map(&dir.join("coverage.grovemap")).unwrap();
    assert!(map.looks().is_some());
    // The bag maps again, with the corridors' trees, to exactly the worker hits the run
    // offered (the scenario's poses are exact and its classifier perfect; delta 0.3 m
    // separates workers from trees).
    let report: serde_json::Value = serde_json::from_str(&report).unwrap();
    let offered = report["hits"]["offered"].as_u64().unwrap();
    assert!(offered > 100, "{offered}");
    let again = dir.join("again.grovemap");
    let stdout = grovemap_ok(&[
        "map",
        "--input",
        bag.to_str().unwrap(),
        "--grove",
        dir.join("run.grove.toml").to_str().unwrap(),
        "--delta",
        "0.3",
        "--slam",
        "false",
        "--quota",
        "100000000",
        "--no-looks",
        "--out",
        again.to_str().unwrap(),
    ]);
    assert_eq!(number_after(&stdout, "offered: "), offered, "{stdout}");
}

#[test]
fn half_life_maps_are_built_and_described() {
    let out = scratch("half-life");
    let o = grovemap(&[
        "demo",
        "--observations",
        "50000",
        "--quota",
        "1000",
        "--half-life-s",
        "30",
        "--resolution",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let map = out.join("map.grovemap");
    let o = grovemap(&["info", map.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    for want in [
        "stored: 1000 observations (quota 1000)",
        "policy: half-life 30 s",
        "key threshold: ",
    ] {
        assert!(s.contains(want), "missing {want:?} in\n{s}");
    }
    // --alpha and --half-life-s exclude each other; a bad half-life is named.
    refused(
        &[
            "demo",
            "--alpha",
            "0.9",
            "--half-life-s",
            "30",
            "--out",
            "x",
        ],
        &["--half-life-s"],
    );
    refused(
        &[
            "demo",
            "--half-life-s",
            "-5",
            "--out",
            out.to_str().unwrap(),
        ],
        &["half_life_s"],
    );
}

#[test]
fn simulate_shift_writes_a_report_and_a_chart() {
    let out = scratch("shift");
    let bag = out.join("run.mcap");
    let o = grovemap(&[
        "simulate",
        "shift",
        "--out",
        out.to_str().unwrap(),
        "--change-s",
        "40",
        "--quota",
        "200",
        "--alphas",
        "1",
        "--half-lives-s",
        "10",
        "--store-seeds",
        "1",
        "--bag",
        bag.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = std::fs::read_to_string(out.join("report.json")).unwrap();
    for want in [
        "\"measured_t50_s\"",
        "\"half_life\"",
        "\"equal_probability\"",
    ] {
        assert!(report.contains(want), "missing {want} in {report}");
    }
    common::assert_picture(&out.join("shift_share.png"), 200);
    assert!(out.join("shift_half-life_10_s.grovemap").exists());

    // The run's bag, mapped again: the robot is parked facing away from the trees, so the
    // corrected pose is the odometry's and every hit the run offered its stores comes back.
    let report: serde_json::Value = serde_json::from_str(&report).unwrap();
    let offered = report["offered"].as_u64().unwrap();
    assert!(offered > 0, "{report}");
    let mapped = out.join("from_bag.grovemap");
    let m = grovemap(&[
        "map",
        "--input",
        bag.to_str().unwrap(),
        "--grove",
        out.join("run.grove.toml").to_str().unwrap(),
        "--delta",
        "0.3",
        "--quota",
        "inf",
        "--no-looks",
        "--out",
        mapped.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&m.stdout);
    assert!(m.status.success(), "{}", String::from_utf8_lossy(&m.stderr));
    assert!(
        text.contains(&format!("offered: {offered} points in ")),
        "{offered} offered in the run; from the bag: {text}"
    );
    assert!(out.join("run.truth.csv").is_file());
}

#[test]
fn a_closed_stdout_is_not_a_failure() {
    // `grovemap info map | head -1`: the reader goes away; the process ends with success and
    // without a panic message.
    let map = demo_map("closed-stdout");
    let mut child = Command::new(env!("CARGO_BIN_EXE_grovemap"))
        .args(["info", map.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // close the read end before anything is printed
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn negative_and_out_of_range_values_get_the_flags_own_messages() {
    // Not clap's "unexpected argument '-5'": the value reaches the flag's check.
    let dir = scratch("negative-values");
    let input = dir.join("none.log");
    let out = dir.join("m.grovemap");
    let (input, out) = (input.to_str().unwrap(), out.to_str().unwrap());
    let sim = dir.join("sim");
    let (sim, scratch_dir) = (sim.to_str().unwrap(), dir.to_str().unwrap());
    let map = |flag: &'static str, value: &'static str| {
        vec!["map", "--input", input, "--out", out, flag, value]
    };
    refused(
        &map("--quota", "-5"),
        &["--quota \"-5\": expected a whole number"],
    );
    refused(
        &map("--looks-quota", "-1"),
        &["--looks-quota \"-1\": expected a whole number"],
    );
    refused(&map("--quota", "0"), &["0 is out of range"]);
    refused(&map("--alpha", "-1"), &["alpha"]);
    refused(&map("--alpha", "20"), &["at most 10"]);
    for (args, what) in [
        (vec!["simulate", "weeds", "--laps", "-2"], "--laps"),
        (
            vec!["slam", "--data", "x", "--delta", "0.3"],
            "cannot be used with",
        ),
        (
            vec!["slam", "--input", "x", "--range-sd", "1"],
            "cannot be used with",
        ),
        (
            vec!["slam", "--data", "x", "--range-sd", "-1"],
            "expected a positive",
        ),
        (vec!["soak", "--quota", "-3"], "--quota"),
        (
            vec![
                "simulate", "slam", "--out", sim, "--log", "r.csv", "--bag", "./r.csv",
            ],
            "would write the same file",
        ),
        (
            vec![
                "simulate",
                "weeds",
                "--rows",
                "2",
                "--out",
                sim,
                "--bag",
                scratch_dir,
            ],
            "is a directory",
        ),
    ] {
        let o = grovemap(&args);
        assert!(!o.status.success(), "grovemap {args:?} succeeded");
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(stderr.contains(what), "{args:?}: {stderr}");
        assert!(
            !stderr.contains("unexpected argument"),
            "{args:?}: {stderr}"
        );
    }
    assert!(!std::path::Path::new(out).exists());
}

#[test]
fn a_log_given_as_a_map_file_gets_the_command_that_maps_it() {
    let bag =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../grovemap-io/tests/data/bags/scans.mcap");
    let b = bag.to_str().unwrap();
    for args in [vec!["info", b], vec!["render", b, "--out", "x.png"]] {
        refused(
            &args,
            &["it reads as a ROS 2 bag (MCAP): make a map of it with `grovemap map --input"],
        );
    }
    let dir = scratch("log-as-map");
    let csv = dir.join("points.csv");
    std::fs::write(&csv, "x,y\n1,2\n").unwrap();
    refused(
        &["info", csv.to_str().unwrap()],
        &["`grovemap query --points"],
    );
    assert!(!std::path::Path::new("x.png").exists());
}

#[test]
fn scans_without_a_mount_in_the_bag_are_warned_about() {
    let bag = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../grovemap-io/tests/data/bags/tf_only.mcap");
    let out = scratch("unmounted").join("m.grovemap");
    let o = grovemap(&[
        "map",
        "--input",
        bag.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("3 scans in frame \"laser\": no chain of transforms"),
        "{stderr}"
    );
}

#[test]
fn a_log_whose_scans_have_no_pose_is_an_error_not_an_empty_map() {
    let dir = scratch("no-pose");
    let log = dir.join("np.csv");
    std::fs::write(
        &log,
        "t,x,y,theta,angle_min,angle_increment,range_max,r0,r1\n0.0,,,,-1,1,30,2,3\n0.1,,,,-1,1,30,2,3\n",
    )
    .unwrap();
    let out = dir.join("np.grovemap");
    refused(
        &[
            "map",
            "--input",
            log.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &["none of its 2 scans has a pose, so nothing was mapped"],
    );
    assert!(!out.exists());
}
