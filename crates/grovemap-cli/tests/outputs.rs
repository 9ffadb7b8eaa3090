//! Outputs and their flags end to end: where saves go (links, FIFOs, descriptors), outputs
//! that are inputs, and the messages and labels of `render`, `export`, `query` and `slam`.
//! Each test is named after the tester's defect it pins.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

mod common;

use common::{grovemap, grovemap_ok, refused};
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    common::scratch_dir("outputs", name)
}

/// A small demo map (it has a grove and a grid) in `dir`.
fn demo_map(dir: &Path) -> PathBuf {
    let out = dir.join("demo");
    grovemap_ok(&[
        "demo",
        "--observations",
        "20000",
        "--quota",
        "1000",
        "--resolution",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    out.join("map.grovemap")
}

/// A scans CSV of 40 scans of 5 beams from (0,0) facing +x, something 3 m ahead in every
/// other scan (as in `cli.rs`), and the map with looks made from it.
fn looks_map(dir: &Path) -> (PathBuf, PathBuf) {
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
    grovemap_ok(&[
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
    (log, out)
}

#[cfg(unix)]
#[test]
fn issue_6_saves_follow_links_and_write_fifos_and_descriptors_directly() {
    let dir = scratch("issue6");
    let map = demo_map(&dir);
    let m = map.to_str().unwrap();
    // A symlink to a CSV elsewhere: the link stays, its target gets the grid.
    std::fs::create_dir_all(dir.join("linkt")).unwrap();
    std::fs::write(dir.join("linkt/target.csv"), "old").unwrap();
    let link = dir.join("link.csv");
    std::os::unix::fs::symlink("linkt/target.csv", &link).unwrap();
    grovemap_ok(&["export", m, "--csv", link.to_str().unwrap()]);
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    let target = std::fs::read_to_string(dir.join("linkt/target.csv")).unwrap();
    assert!(
        target.starts_with("x_m,y_m,density_per_m2\n"),
        "{target:.80}"
    );

    // A FIFO: its reader receives the grid, and it stays a FIFO.
    let fifo = dir.join("grid.fifo");
    assert!(
        std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read_to_string(&fifo).unwrap())
    };
    grovemap_ok(&["export", m, "--csv", fifo.to_str().unwrap()]);
    let got = reader.join().unwrap();
    assert!(got.starts_with("x_m,y_m,density_per_m2\n"), "{got:.80}");
    use std::os::unix::fs::FileTypeExt as _;
    assert!(
        std::fs::symlink_metadata(&fifo)
            .unwrap()
            .file_type()
            .is_fifo()
    );

    // The process's own stdout through a link in the scratch directory (never the system's
    // /dev/stdout, which an old build would replace): the grid is printed, the link kept.
    if Path::new("/proc/self/fd/1").exists() {
        let out = dir.join("stdout.csv");
        std::os::unix::fs::symlink("/proc/self/fd/1", &out).unwrap();
        let stdout = grovemap_ok(&["export", m, "--csv", out.to_str().unwrap()]);
        assert!(stdout.contains("x_m,y_m,density_per_m2\n"), "{stdout:.300}");
        assert!(
            std::fs::symlink_metadata(&out)
                .unwrap()
                .file_type()
                .is_symlink()
        );
    }
}

#[test]
fn issue_7_an_output_that_is_an_input_is_refused_before_any_work() {
    let dir = scratch("issue7");
    let (log, looks) = looks_map(&dir);
    let log_bytes = std::fs::read(&log).unwrap();
    let l = log.to_str().unwrap();
    refused(
        &["map", "--input", l, "--out", l],
        &["scans.csv", "destroy the input"],
    );
    assert_eq!(std::fs::read(&log).unwrap(), log_bytes, "the log is intact");
    // Another spelling of the same path.
    let other = dir.join(".").join("scans.csv");
    refused(
        &["map", "--input", l, "--out", other.to_str().unwrap()],
        &["destroy the input"],
    );
    assert_eq!(std::fs::read(&log).unwrap(), log_bytes);

    let map_bytes = std::fs::read(&looks).unwrap();
    let m = looks.to_str().unwrap();
    refused(&["render", m, "--out", m], &["destroy the input"]);
    refused(&["export", m, "--npy", m], &["destroy the input"]);
    #[cfg(unix)]
    {
        let link = dir.join("link.csv");
        std::os::unix::fs::symlink(&looks, &link).unwrap();
        refused(
            &["export", m, "--csv", link.to_str().unwrap()],
            &["destroy the input"],
        );
    }
    assert_eq!(
        std::fs::read(&looks).unwrap(),
        map_bytes,
        "the map is intact"
    );
    // --append reads and rewrites its own --out: still allowed.
    grovemap_ok(&["map", "--input", l, "--out", m, "--append"]);
}

#[test]
fn issue_8_render_draws_the_maps_grove_by_default() {
    let dir = scratch("issue8");
    let map = demo_map(&dir);
    let png = dir.join("fig.png");
    let stdout = grovemap_ok(&[
        "render",
        map.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(stdout.contains("trees from the map's grove"), "{stdout}");
    let trees = dir.join("trees.csv");
    std::fs::write(&trees, "x,y\n1,1\n2,2\n").unwrap();
    let stdout = grovemap_ok(&[
        "render",
        map.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
        "--trees",
        trees.to_str().unwrap(),
    ]);
    assert!(stdout.contains("drew 2 trees from --trees"), "{stdout}");
}

#[test]
fn issue_9_slam_checks_its_scale_and_duration_and_honours_no_picture() {
    let dir = scratch("issue9");
    let (log, _) = looks_map(&dir);
    let l = log.to_str().unwrap();
    let out = dir.join("slam");
    let o = out.to_str().unwrap();
    for bad in ["--duration-s=-1", "--duration-s=0", "--duration-s=nan"] {
        refused(
            &["slam", "--input", l, "--out", o, bad],
            &["--duration-s", "positive"],
        );
    }
    for bad in ["--px-per-m=-1", "--px-per-m=nan", "--px-per-m=inf"] {
        refused(&["slam", "--input", l, "--out", o, bad], &["--px-per-m"]);
    }
    refused(
        &[
            "slam",
            "--dataset",
            "victoria-park",
            "--data",
            o,
            "--duration-s=-5",
        ],
        &["--duration-s", "positive"],
    );
    // --px-per-m 0: no picture, with --input too.
    grovemap_ok(&["slam", "--input", l, "--out", o, "--px-per-m", "0"]);
    assert!(out.join("trajectory.csv").exists());
    assert!(!out.join("slam.png").exists(), "--px-per-m 0 drew slam.png");
    // --duration-s stops early with --input too: 40 scans over 3.9 s, 1 s of them.
    grovemap_ok(&["slam", "--input", l, "--out", o, "--duration-s", "1"]);
    let traj = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert_eq!(traj.lines().count(), 1 + 11, "{traj}");

    // With the dataset, a scale too large for the picture is refused before SLAM runs.
    let data = common::shared_data("victoria-park/tree_detections.dat");
    if let Some(data) = data.as_deref().and_then(std::path::Path::parent) {
        let vp = dir.join("vp");
        let msg = refused(
            &[
                "slam",
                "--data",
                data.to_str().unwrap(),
                "--out",
                vp.to_str().unwrap(),
                "--duration-s",
                "60",
                "--px-per-m",
                "1e4",
            ],
            &["--px-per-m 10000", "or less"],
        );
        assert!(!vp.join("report.json").exists(), "{msg}");
        assert!(!vp.join("slam_trajectory.csv").exists(), "{msg}");
        // A laser mounted 3 km ahead puts the landmarks far outside GPS and dead reckoning,
        // past the scale checked up front: the picture is drawn smaller, not lost.
        let o = common::grovemap(&[
            "slam",
            "--data",
            data.to_str().unwrap(),
            "--out",
            vp.to_str().unwrap(),
            "--duration-s",
            "30",
            "--laser-x",
            "3000",
        ]);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{stderr}");
        assert!(stderr.contains("tracks.png is drawn at"), "{stderr}");
        let file = std::fs::File::open(vp.join("tracks.png")).unwrap();
        let info = png::Decoder::new(std::io::BufReader::new(file))
            .read_info()
            .unwrap();
        let (w, h) = (info.info().width, info.info().height);
        assert!(w <= 8000 && h <= 8000 && w.max(h) > 7000, "{w} x {h}");
    } else {
        eprintln!("skipped: no Victoria Park dataset");
    }
}

#[test]
fn issue_11_an_unlimited_nav2_mask_is_warned_about_and_robot_side_checked() {
    let dir = scratch("issue11");
    let map = demo_map(&dir);
    let m = map.to_str().unwrap();
    let mask = dir.join("mask");
    let k = mask.to_str().unwrap();
    refused(
        &["export", m, "--nav2-mask", k, "--robot-side", "0"],
        &["--robot-side", "positive"],
    );
    // A threshold above every p: all "no limit", and the warning says what p reaches.
    let o = grovemap(&["export", m, "--nav2-mask", k, "--p-min", "0.99"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("warning: the speed mask limits no cell")
            && stderr.contains("the largest p is")
            && stderr.contains("lower --p-min"),
        "{stderr}"
    );
    // The defaults limit the cells where objects are (the demo's weeds and worker).
    let o = grovemap(&["export", m, "--nav2-mask", k]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!stderr.contains("limits no cell"), "{stderr}");
    let pgm = std::fs::read(mask.join("speed_mask.pgm")).unwrap();
    // The pixels follow the header's third line break ("P5", "W H", "255").
    let start = pgm
        .iter()
        .enumerate()
        .filter(|(_, b)| **b == b'\n')
        .nth(2)
        .unwrap()
        .0
        + 1;
    assert!(pgm[start..].iter().any(|&v| (1..100).contains(&v)));
}

#[test]
fn issue_12_messages_name_the_flag_the_value_and_the_requested_path() {
    let dir = scratch("issue12");
    let map = demo_map(&dir);
    let m = map.to_str().unwrap();
    let png = dir.join("x.png");
    let p = png.to_str().unwrap();
    let msg = refused(
        &["render", m, "--out", p, "--extent", "nan,0,1,1"],
        &["--extent", "NaN is not a finite number"],
    );
    assert!(!msg.contains("--rect"), "{msg}");
    let msg = refused(
        &["export", m, "--csv", p, "--extent", "nan,0,1,1"],
        &["--extent"],
    );
    assert!(!msg.contains("--rect"), "{msg}");
    let msg = refused(
        &["map", "--input", m, "--out", p, "--grid", "nan,0,1,1"],
        &["--grid", "NaN is not a finite number"],
    );
    assert!(!msg.contains("--rect"), "{msg}");
    let msg = refused(
        &["query", m, "--at", "1,1", "--layer", "bogus"],
        &[
            "\"bogus\" is not a layer",
            "hits, effort, presence or confidence",
        ],
    );
    assert!(!msg.contains("NaN"), "{msg}");
    // An output under a regular file: the error names the path asked for.
    std::fs::write(dir.join("afile"), "x").unwrap();
    let bad = dir.join("afile").join("x.csv");
    let msg = refused(
        &["export", m, "--csv", bad.to_str().unwrap()],
        &[bad.to_str().unwrap()],
    );
    assert!(!msg.contains(".tmp-"), "{msg}");
}

#[test]
fn issue_13_empty_windows_are_refused_and_an_empty_zoom_is_warned_about() {
    let dir = scratch("issue13");
    let map = demo_map(&dir);
    let m = map.to_str().unwrap();
    let png = dir.join("x.png");
    let p = png.to_str().unwrap();
    refused(
        &["render", m, "--out", p, "--extent", "0,0,0,0"],
        &["--extent", "empty window"],
    );
    refused(
        &["render", m, "--out", p, "--zoom", "0,0,0,0"],
        &["--zoom", "empty window"],
    );
    assert!(!png.exists());
    // A zoom outside the picture's grid is refused; one inside it but away from the data
    // is drawn, with a warning.
    refused(
        &["render", m, "--out", p, "--zoom", "1000,1000,1010,1010"],
        &["--zoom 1000,1000,1010,1010 lies outside the picture's grid"],
    );
    assert!(!png.exists());
    let o = grovemap(&[
        "render",
        m,
        "--out",
        p,
        "--extent=-3,-3,1010,1010",
        "--resolution",
        "5",
        "--zoom",
        "1000,1000,1010,1010",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("warning: --zoom 1000,1000,1010,1010 holds no stored observation"),
        "{stderr}"
    );
}

#[test]
fn issue_15_layer_outputs_are_labelled_and_unknown_cells_explained() {
    let dir = scratch("issue15");
    let (_, looks) = looks_map(&dir);
    let m = looks.to_str().unwrap();
    let csv = dir.join("presence.csv");
    let mask = dir.join("mask");
    let stdout = grovemap_ok(&[
        "export",
        m,
        "--layer",
        "presence",
        "--csv",
        csv.to_str().unwrap(),
        "--nav2-mask",
        mask.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with("x_m,y_m,presence\n"), "{text:.80}");
    assert!(stdout.contains("unknown cells are NaN"), "{stdout}");
    assert!(!stdout.contains("m square"), "{stdout}");
    assert!(
        stdout.contains("presence probability of each cell"),
        "{stdout}"
    );
    let o = grovemap(&["query", m, "--at", "3,0", "--layer", "confidence"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let q = String::from_utf8_lossy(&o.stdout);
    assert_eq!(q.lines().next(), Some("x,y,confidence"), "{q}");
    assert_eq!(q.lines().nth(1).unwrap().split(',').count(), 3, "{q}");
    let o = grovemap(&["query", m, "--at", "3,0", "--layer", "presence"]);
    let q = String::from_utf8_lossy(&o.stdout);
    assert_eq!(q.lines().next(), Some("x,y,presence,confidence"), "{q}");
    // --help says what the files hold where the presence is unknown.
    let help = grovemap_ok(&["export", "--help"]);
    assert!(help.contains("NaN"), "{help}");
}

#[test]
fn an_output_to_standard_output_holds_only_its_own_bytes() {
    let dir = scratch("stdout-output");
    let map = demo_map(&dir);
    let map = map.to_str().unwrap();
    // The report would otherwise be mixed into the CSV: it goes to standard error instead.
    for csv in [&["--csv", "/dev/stdout"][..], &["--csv=/dev/stdout"][..]] {
        let mut args = vec!["export", map, "--resolution", "0.5"];
        args.extend_from_slice(csv);
        let o = grovemap(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let stdout = String::from_utf8(o.stdout).unwrap();
        let mut lines = stdout.lines();
        assert_eq!(lines.next(), Some("x_m,y_m,density_per_m2"));
        let rows: Vec<&str> = lines.collect();
        assert!(rows.len() > 100);
        for row in rows {
            let fields: Vec<f64> = row.split(',').map(|f| f.parse().unwrap()).collect();
            assert_eq!(fields.len(), 3, "{row}");
        }
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(stderr.contains("wrote /dev/stdout"), "{stderr}");
    }
    // A PNG to standard output is the whole PNG and nothing after it.
    let o = grovemap(&["render", map, "--out", "/dev/stdout"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(&o.stdout[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(&o.stdout[o.stdout.len() - 8..], b"IEND\xaeB`\x82");
}

#[test]
fn render_holds_the_trajectory_and_refuses_a_zoom_outside_the_grid() {
    let dir = scratch("render-extent");
    let map = demo_map(&dir);
    let map = map.to_str().unwrap();
    // A trajectory beyond the map: the picture widens to hold it, at the same cell size.
    let path = dir.join("path.csv");
    std::fs::write(&path, "x,y\n-20,-10\n0,0\n40,30\n").unwrap();
    let png = dir.join("wide.png");
    let plain = grovemap_ok(&["render", map, "--out", png.to_str().unwrap()]);
    let wide = grovemap_ok(&[
        "render",
        map,
        "--trajectory",
        path.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(wide.contains("to hold the trajectory"), "{wide}");
    let cells = |s: &str| -> (u64, u64) {
        let at = s.find(" cells of").unwrap();
        let head = &s[..at];
        let dims = head.rsplit('(').next().unwrap();
        let dims = dims.split(", ").last().unwrap();
        let (w, h) = dims.rsplit_once(" x ").unwrap();
        let w = w.rsplit(' ').next().unwrap();
        (w.parse().unwrap(), h.parse().unwrap())
    };
    let (pw, ph) = cells(&plain);
    let (ww, wh) = cells(&wide);
    assert!(ww > pw && wh > ph, "{plain}\n{wide}");
    common::assert_picture(&png, 200);
    // A given --extent is kept as given.
    let kept = grovemap_ok(&[
        "render",
        map,
        "--trajectory",
        path.to_str().unwrap(),
        "--extent=-1,-1,1,1",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(!kept.contains("to hold the trajectory"), "{kept}");
    // A zoom that misses the grid is refused, and the old picture is left.
    let before = std::fs::read(&png).unwrap();
    let o = grovemap(&[
        "render",
        map,
        "--extent",
        "0,0,1,1",
        "--zoom",
        "5,5,6,6",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("--zoom 5,5,6,6 lies outside"), "{stderr}");
    assert_eq!(std::fs::read(&png).unwrap(), before);
}

/// The width, height and pixels (top row first) of a binary PGM.
fn pgm_pixels(path: &Path) -> (usize, usize, Vec<u8>) {
    let pgm = std::fs::read(path).unwrap();
    let breaks: Vec<usize> = pgm
        .iter()
        .enumerate()
        .filter(|(_, b)| **b == b'\n')
        .map(|(i, _)| i)
        .take(3)
        .collect();
    let size = std::str::from_utf8(&pgm[breaks[0] + 1..breaks[1]]).unwrap();
    let mut wh = size.split(' ').map(|v| v.parse::<usize>().unwrap());
    let (w, h) = (wh.next().unwrap(), wh.next().unwrap());
    let pixels = pgm[breaks[2] + 1..].to_vec();
    assert_eq!(pixels.len(), w * h);
    (w, h, pixels)
}

#[test]
fn a_cropped_extent_keeps_the_speed_limits_at_its_edges() {
    // The limit of a cell is the hits' mass in the robot's square around it: at the edge of a
    // cropped --extent that square reaches past the grid, and the objects there still count.
    let dir = scratch("cropped-mask");
    let map = demo_map(&dir);
    let m = map.to_str().unwrap();
    let mask = |name: &str, extent: &str| {
        let out = dir.join(name);
        grovemap_ok(&[
            "export",
            m,
            "--extent",
            extent,
            "--resolution",
            "0.5",
            "--robot-side",
            "2",
            "--nav2-mask",
            out.to_str().unwrap(),
        ]);
        pgm_pixels(&out.join("speed_mask.pgm"))
    };
    let (fw, fh, full) = mask("full", "0,0,50,54");
    let (cw, ch, cropped) = mask("cropped", "20,20,30,30");
    assert_eq!((fw, fh, cw, ch), (100, 108, 20, 20));
    // Cell (i, j) of the cropped grid is cell (i + 40, j + 40) of the full one; PGM rows run
    // from the top (the largest y).
    let mut limited = 0;
    for j in 0..ch {
        for i in 0..cw {
            let c = cropped[(ch - 1 - j) * cw + i];
            let f = full[(fh - 1 - (j + 40)) * fw + i + 40];
            assert_eq!(c, f, "cell ({i}, {j}) of the cropped mask");
            limited += usize::from(c != 100);
        }
    }
    // The demo has objects in this window: the comparison is not of empty masks.
    assert!(limited > 20, "{limited} cells limited");
}

#[test]
fn a_nav2_mask_that_names_a_file_is_refused_before_the_grid() {
    let dir = scratch("mask-is-a-file");
    let map = demo_map(&dir);
    let file = dir.join("mask");
    std::fs::write(&file, "precious").unwrap();
    let o = grovemap(&[
        "export",
        map.to_str().unwrap(),
        "--nav2-mask",
        file.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("--nav2-mask") && stderr.contains("is a file, not a directory"),
        "{stderr}"
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        !stdout.contains("grid ("),
        "the grid was computed: {stdout}"
    );
    assert_eq!(std::fs::read(&file).unwrap(), b"precious");
}

#[test]
fn a_presence_mask_summary_names_the_unknown_cells_real_value() {
    let dir = scratch("presence-unknown-value");
    let (_, looks) = looks_map(&dir);
    let mask = dir.join("mask");
    let stdout = grovemap_ok(&[
        "export",
        looks.to_str().unwrap(),
        "--layer",
        "presence",
        "--unknown-percent",
        "40",
        "--nav2-mask",
        mask.to_str().unwrap(),
    ]);
    assert!(stdout.contains("unknown cells 40"), "{stdout}");
    assert!(!stdout.contains("255"), "{stdout}");
}
