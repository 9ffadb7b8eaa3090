//! Regression tests of `grovemap simulate ...` and `grovemap demo`, one per defect the tester
//! found (numbered as in the report): outputs whatever happens to standard output, flags
//! checked up front and named in errors, no NaN or inf on the console.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use common::grovemap;

fn scratch(name: &str) -> PathBuf {
    common::scratch_dir("regress", name)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// `grovemap args` with standard output closed before anything is printed (`| head -0`).
fn with_closed_stdout(args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_grovemap"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    child.wait_with_output().unwrap()
}

/// Asserts that `grovemap args` fails with an error naming every one of `want`, having
/// printed nothing on standard output: the job (which reports as it goes) never started, so
/// the flag was checked up front. (No wall-clock bound: the machines are shared.)
fn refused_up_front(args: &[&str], want: &[&str]) -> String {
    let o = grovemap(args);
    let e = stderr(&o);
    assert!(!o.status.success(), "grovemap {args:?} succeeded");
    assert!(!e.contains("panicked"), "{e}");
    for w in want {
        assert!(e.contains(w), "{w:?} not in: {e}");
    }
    assert!(
        stdout(&o).is_empty(),
        "printed before refusing: {}",
        stdout(&o)
    );
    e
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn assert_no_nan_or_inf(text: &str) {
    for bad in ["NaN", "inf ", "inf)", "inf,", "inf m", "inf\n"] {
        assert!(!text.contains(bad), "{bad:?} in: {text}");
    }
}

// 1. A closed standard output: the files are still written, the status is success.
#[test]
fn defect_01_closed_stdout_still_writes_the_files() {
    let out = scratch("closed-demo");
    let o = with_closed_stdout(&[
        "demo",
        "--observations",
        "20000",
        "--quota",
        "500",
        "--resolution",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    for f in ["map.grovemap", "stored.csv", "density.png"] {
        assert!(out.join(f).is_file(), "demo: {f} missing");
    }

    let out = scratch("closed-trial");
    let o = with_closed_stdout(&[
        "simulate",
        "trial",
        "--duration-s",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "report.json",
        "series.csv",
        "fig11_speed.png",
        "fig10_map.png",
        "trial.grovemap",
    ] {
        assert!(out.join(f).is_file(), "trial: {f} missing");
    }

    let out = scratch("closed-shift");
    let o = with_closed_stdout(&[
        "simulate",
        "shift",
        "--change-s",
        "10",
        "--store-seeds",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["report.json", "shift_share.png"] {
        assert!(out.join(f).is_file(), "shift: {f} missing");
    }
}

// 2. A full standard output: the files are written, one clear error, status 1 (not a panic).
#[test]
fn defect_02_full_stdout_is_a_clear_error_after_the_files() {
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        return; // not Linux
    };
    let out = scratch("full-demo");
    let o = Command::new(env!("CARGO_BIN_EXE_grovemap"))
        .args([
            "demo",
            "--observations",
            "20000",
            "--quota",
            "500",
            "--resolution",
            "1",
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(Stdio::from(full))
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    assert!(e.contains("error: writing to standard output"), "{e}");
    assert!(e.contains("No space left on device"), "{e}");
    for f in ["map.grovemap", "stored.csv", "density.png"] {
        assert!(out.join(f).is_file(), "demo: {f} missing");
    }
}

// 3. Quotas below kde2d's 20 points are refused before the simulation.
#[test]
fn defect_03_small_quotas_are_refused_up_front() {
    let out = scratch("quota");
    let o = out.to_str().unwrap();
    for (which, q) in [("weeds", "5"), ("workers", "19"), ("weeds", "0")] {
        refused_up_front(
            &["simulate", which, "--quota", q, "--laps", "2", "--out", o],
            &[
                "--quota",
                "at least 20",
                "kde2d needs 20 stored observations",
            ],
        );
    }
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 0);
}

// 4. `--grid` is checked at parse time against the range its help states.
#[test]
fn defect_04_grid_outside_its_stated_range_is_refused_up_front() {
    let out = scratch("grid");
    let o = out.to_str().unwrap();
    for which in ["weeds", "workers"] {
        for g in ["0", "8", "15", "8192", "-1"] {
            refused_up_front(
                &["simulate", which, "--grid", g, "--out", o],
                &["--grid", "16..=4096"],
            );
        }
    }
    let help = stdout(&grovemap(&["simulate", "weeds", "--help"]));
    assert!(help.contains("16..=4096"), "{help}");
}

// 5. Thick series lines spike at sharp turns; the chart clips them to the plotting area.
#[test]
fn defect_05_chart_series_stay_inside_the_plotting_area() {
    let out = scratch("chart");
    let path = out.join("speed.png");
    // A speed around 0.2 m/s that drops to 0 for one sample now and then (a safety stop), over
    // 500 s at 0.1 s: the turns back are far sharper than a pixel.
    let points: Vec<(f64, f64)> = (0..5000)
        .map(|k| {
            let t = f64::from(k) * 0.1;
            let v = if k % 397 == 0 || k % 397 == 2 {
                0.0
            } else {
                0.2 + 0.01 * ((k % 7) as f64)
            };
            (t, v)
        })
        .collect();
    let chart = grovemap_io::LineChart {
        title: "speeds".to_owned(),
        x_label: "time (s)".to_owned(),
        y_label: "m/s".to_owned(),
        series: vec![
            grovemap_io::Series {
                label: "reference".to_owned(),
                points: points.iter().map(|&(t, _)| (t, 0.6)).collect(),
            },
            grovemap_io::Series {
                label: "commanded".to_owned(),
                points,
            },
        ],
        log_y: false,
        size_px: (1400, 600),
    };
    grovemap_io::render_line_chart(&path, &chart).unwrap();
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let (w, h) = (info.width as usize, info.height as usize);
    let bpp = info.line_size / w;
    // The bottom 36 rows hold only the tick labels and the axis title (black and grey): no
    // red of the commanded series.
    let mut red = Vec::new();
    for y in h - 36..h {
        for x in 0..w {
            let p = &buf[y * info.line_size + x * bpp..][..3];
            if p[0] > 170 && p[1] < 110 && p[2] < 100 {
                red.push((x, y));
            }
        }
    }
    assert!(
        red.is_empty(),
        "series pixels below the axis: {:?}",
        &red[..red.len().min(10)]
    );
}

// 6. Small alphas: the theory t50 is finite (log space), not inf / null.
#[test]
fn defect_06_shift_theory_t50_for_small_alpha_is_finite() {
    let out = scratch("shift-alpha");
    let o = grovemap(&[
        "simulate",
        "shift",
        "--alphas",
        "0.1,0.01,0.001",
        "--half-lives-s",
        "",
        "--change-s",
        "10",
        "--store-seeds",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(!s.contains("inf s"), "{s}");
    let report = json(&out.join("report.json"));
    for p in report["policies"].as_array().unwrap() {
        let t = p["theory_t50_s"].as_f64();
        assert!(t.is_some_and(|t| t.is_finite() && t >= 0.0), "{p}");
    }
}

// 7. Undefined figures read "n/a (...)" on the console and null in the report.
#[test]
fn defect_07_undefined_values_are_na_not_nan_or_inf() {
    // A trial too short to reach any zone but the start, or meet any object.
    let out = scratch("na-trial");
    let o = grovemap(&[
        "simulate",
        "trial",
        "--duration-s",
        "0.05",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    assert_no_nan_or_inf(&s);
    assert!(s.contains("n/a ("), "{s}");
    let r = json(&out.join("report.json"));
    let stool = &r["results"]["zones_whole_run"]["stool"];
    if stool["samples"] == 0 {
        assert!(stool["mean_speed_mps"].is_null(), "{stool}");
        assert!(stool["stopped_fraction"].is_null(), "{stool}");
    }

    // Shift: the run is shorter than the 60 s and 300 s columns.
    let out = scratch("na-shift");
    let o = grovemap(&[
        "simulate",
        "shift",
        "--change-s",
        "10",
        "--store-seeds",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    assert_no_nan_or_inf(&s);
    assert!(s.contains(" n/a "), "{s}");
    assert!(
        s.contains("n/a: no sample that long after the change"),
        "{s}"
    );

    // Coverage with one stored hit and one stored look: ratios over nothing.
    let out = scratch("na-coverage");
    let o = grovemap(&[
        "simulate",
        "coverage",
        "--quota",
        "1",
        "--looks-quota",
        "1",
        "--passes-busy",
        "2",
        "--corridor-length",
        "8",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_no_nan_or_inf(&stdout(&o));

    // SLAM without a prior map: no prior trees to score, not a perfect 0 m.
    let out = scratch("na-slam");
    let o = grovemap(&[
        "simulate",
        "slam",
        "--prior",
        "none",
        "--rows",
        "2",
        "--trees-per-row",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(
        s.contains("tree error, all trees (0): n/a (no trees in the map to compare)"),
        "{s}"
    );
    let r = json(&out.join("report.json"));
    let all = &r["tree_error"]["all_trees"];
    assert_eq!(all["trees"], 0);
    assert!(all["slam_rms_m"].is_null(), "{all}");
    assert!(all["nominal_rms_m"].is_null(), "{all}");
}

// 8. `--frame-rate`: only with `--pedestrians`, always checked, bounded; an implausible walk
// is warned about.
#[test]
fn defect_08_frame_rate_is_checked_and_needs_pedestrians() {
    let out = scratch("frame-rate");
    let o = out.to_str().unwrap();
    let e = refused_up_front(
        &["simulate", "trial", "--frame-rate", "25", "--out", o],
        &["--frame-rate", "--pedestrians"],
    );
    assert!(e.contains("required"), "{e}");
    let file = out.join("obsmat.txt");
    let mut obsmat = String::new();
    for k in 0..20 {
        obsmat.push_str(&format!(
            "{} 3 {:.2} 0 1.0 0 0 0\n",
            10 * k,
            0.3 * f64::from(k)
        ));
    }
    std::fs::write(&file, obsmat).unwrap();
    let f = file.to_str().unwrap();
    for bad in ["nan", "0", "-5", "1e9"] {
        refused_up_front(
            &[
                "simulate",
                "trial",
                "--pedestrians",
                f,
                "--frame-rate",
                bad,
                "--out",
                o,
            ],
            &["--frame-rate"],
        );
    }
    // 0.3 m per 10 frames at 1000 Hz: 30 m/s.
    let o = grovemap(&[
        "simulate",
        "trial",
        "--duration-s",
        "1",
        "--pedestrians",
        f,
        "--frame-rate",
        "1000",
        "--out",
        o,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("warning: the recorded person walks at"), "{e}");
    assert!(e.contains("--frame-rate 1000"), "{e}");
}

// 9. Durations are bounded; the simulated time printed is the real one.
#[test]
fn defect_09_durations_are_bounded_and_reported_as_simulated() {
    let out = scratch("duration");
    let o = out.to_str().unwrap();
    for bad in ["1e308", "86401", "inf", "nan", "0"] {
        refused_up_front(
            &["simulate", "trial", "--duration-s", bad, "--out", o],
            &["--duration-s"],
        );
    }
    refused_up_front(
        &["simulate", "shift", "--change-s", "1e9", "--out", o],
        &["--change-s"],
    );
    let r = grovemap(&["simulate", "trial", "--duration-s", "0.05", "--out", o]);
    assert!(r.status.success(), "{}", stderr(&r));
    let s = stdout(&r);
    assert!(s.contains("trial: 0.1 s simulated"), "{s}");
    assert!(s.contains("rounded up"), "{s}");
}

// 10. Errors name the flag that is wrong, once, and say what is wrong.
#[test]
fn defect_10_errors_name_the_flag_once() {
    let out = scratch("errors");
    let o = out.to_str().unwrap();
    for bad in ["0", "2147483648", "nan"] {
        let e = refused_up_front(
            &["simulate", "weeds", "--looks-quota", bad, "--out", o],
            &["--looks-quota"],
        );
        assert!(!e.contains("--quota \""), "{e}");
        assert!(!e.contains("parameter `quota`"), "{e}");
    }
    let e = refused_up_front(
        &[
            "simulate",
            "weeds",
            "--quota",
            "18446744073709551615",
            "--out",
            o,
        ],
        &["--quota", "18446744073709551615"],
    );
    assert!(!e.contains("18446744073709552000"), "{e}");
    let e = refused_up_front(
        &[
            "simulate",
            "trial",
            "--pedestrians",
            "/nonexistent/people.txt",
            "--out",
            o,
        ],
        &["--pedestrians", "/nonexistent/people.txt"],
    );
    assert_eq!(e.matches("os error 2").count(), 1, "{e}");
    let e = refused_up_front(
        &[
            "simulate",
            "slam",
            "--log",
            "/nonexistent/dir/x.csv",
            "--out",
            o,
        ],
        &["--log", "/nonexistent/dir", "does not exist"],
    );
    assert!(!e.contains(".tmp-"), "{e}");
    for (which, flag) in [
        ("trial", "--duration-s"),
        ("shift", "--change-s"),
        ("coverage", "--presence"),
        ("coverage", "--resolution"),
        ("slam", "--delta"),
    ] {
        let e = refused_up_front(&["simulate", which, flag, "-5", "--out", o], &[flag]);
        assert!(!e.contains("unexpected argument"), "{e}");
    }
    let e = refused_up_front(
        &["demo", "--resolution", "-5", "--out", o],
        &["--resolution"],
    );
    assert!(!e.contains("unexpected argument"), "{e}");
}

// 11. Resolutions are checked before the run.
#[test]
fn defect_11_resolutions_are_checked_up_front() {
    let out = scratch("resolution");
    let o = out.to_str().unwrap();
    for bad in ["0", "nan", "1e-6"] {
        refused_up_front(
            &["demo", "--resolution", bad, "--out", o],
            &["--resolution"],
        );
        refused_up_front(
            &["simulate", "coverage", "--resolution", bad, "--out", o],
            &["--resolution"],
        );
    }
}

// 12. Laps are numbered from 1 in series.csv, as in the report and on the console.
#[test]
fn defect_12_trial_laps_are_numbered_from_one_everywhere() {
    let out = scratch("laps");
    let o = grovemap(&[
        "simulate",
        "trial",
        "--duration-s",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|&c| c == "lap").unwrap();
    for line in lines {
        assert_eq!(line.split(',').nth(col), Some("1"), "{line}");
    }
    let r = json(&out.join("report.json"));
    assert_eq!(r["results"]["laps"], 0);
    assert!(
        r["results"]["lap_numbering"]
            .as_str()
            .unwrap()
            .contains("1-based")
    );
    assert!(stdout(&o).contains("0 laps completed (lap 1 under way)"));
}

// 13. `--log run.csv` writes run.truth.csv, as the help says.
#[test]
fn defect_13_simulate_slam_log_truth_file_name() {
    let out = scratch("slam-log");
    let log = out.join("run.csv");
    let o = grovemap(&[
        "simulate",
        "slam",
        "--rows",
        "2",
        "--trees-per-row",
        "3",
        "--log",
        log.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("run.csv").is_file());
    assert!(out.join("run.truth.csv").is_file());
    assert!(!out.join("run.csv.truth.csv").exists());
    let help = stdout(&grovemap(&["simulate", "slam", "--help"]));
    assert!(help.contains("run.truth.csv"), "{help}");
}

// 14. Shift times with one decimal, as in the report; the snapping is said.
#[test]
fn defect_14_shift_prints_the_times_it_used() {
    let out = scratch("shift-times");
    let o = grovemap(&[
        "simulate",
        "shift",
        "--change-s",
        "1",
        "--store-seeds",
        "1",
        "--half-lives-s",
        "",
        "--alphas",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(
        s.contains("leaves the old area at 5.5 s (--change-s 1 snapped to whole 4 s walks)"),
        "{s}"
    );
    assert!(s.contains("enters the new one at 10.5 s"), "{s}");
    let r = json(&out.join("report.json"));
    assert_eq!(r["leave_old_area_s"], 5.5);
}

// 15 and 16. The weeds run's timing has a look-recording stage; workers' single-lap line
// reads once; the trial's estimator is an object; progress never shows an empty message.
#[test]
fn defect_15_16_timing_includes_looks_and_reports_read_well() {
    let out = scratch("weeds-timing");
    let o = grovemap(&[
        "simulate",
        "weeds",
        "--rows",
        "2",
        "--trees-per-row",
        "3",
        "--grid",
        "32",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Wall-clock figures are in timing.json, not in the report a seed fixes.
    assert!(json(&out.join("report.json")).get("timing").is_none());
    let r = json(&out.join("timing.json"));
    let stages: Vec<&str> = r["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["stage"].as_str().unwrap())
        .collect();
    assert!(stages.contains(&"look recording"), "{stages:?}");
    assert!(r["series"]["look_recording_ms"].is_array());
    // An open-loop run drives no controller: no column for it.
    assert!(!stages.contains(&"controller"), "{stages:?}");
    assert!(r["series"].get("controller_ms").is_none());
    assert!(stdout(&o).contains("look recording"));

    let out = scratch("workers-one-lap");
    let o = grovemap(&[
        "simulate",
        "workers",
        "--rows",
        "2",
        "--trees-per-row",
        "3",
        "--laps",
        "1",
        "--quota",
        "2000",
        "--grid",
        "32",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(!s.contains("lap(s)"), "{s}");
    let line = s
        .lines()
        .find(|l| l.starts_with("casual path relative density"))
        .unwrap();
    assert_eq!(line.matches("after 1 lap").count(), 1, "{line}");

    let out = scratch("trial-estimator");
    let o = grovemap(&[
        "simulate",
        "trial",
        "--duration-s",
        "0.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = json(&out.join("report.json"));
    let e = &r["parameters"]["estimator"];
    assert_eq!(e["kind"], "lattice", "{e}");
    assert_eq!(e["nx"], 5);
    assert_eq!(e["ny"], 5);
}

// 16. A huge alpha underflows p to 0: said in words, not `0.0000e0`.
#[test]
fn defect_16_demo_prints_tiny_and_zero_p_readably() {
    // The largest alpha with one period of 4000 times the quota: p = 4000^-10 ~ 1e-36.
    let out = scratch("demo-alpha");
    let o = grovemap(&[
        "demo",
        "--observations",
        "20000",
        "--per-period",
        "20000",
        "--quota",
        "5",
        "--alpha",
        "10",
        "--resolution",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(!s.contains("0.0000e0"), "{s}");
    assert!(s.contains("p = 9.5367e-37"), "{s}");
    // An alpha that would underflow p to 0 is refused before anything is written.
    let out = scratch("demo-huge-alpha");
    let o = grovemap(&["demo", "--alpha", "1e9", "--out", out.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("expected at most 10"), "{}", stderr(&o));
    assert_eq!(std::fs::read_dir(&out).map_or(0, |d| d.count()), 0);
}

// Grove size and laps are bounded, so that a mistyped `--rows 1000000` or `--laps 5000` is
// refused at once instead of running for days.
#[test]
fn grove_size_and_laps_are_bounded_up_front() {
    let out = scratch("bounds");
    let o = out.to_str().unwrap();
    for (which, flag, value) in [
        ("weeds", "--rows", "1000000"),
        ("workers", "--trees-per-row", "1001"),
        ("weeds", "--laps", "5000"),
        ("slam", "--laps", "1001"),
        ("slam", "--rows", "1"),
    ] {
        refused_up_front(
            &["simulate", which, flag, value, "--out", o],
            &[flag, "must be from"],
        );
    }
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 0);
}

#[test]
fn a_seed_gives_the_same_report_bytes_on_every_run() {
    // The researcher's check of reproducibility: two runs of one seed, byte for byte. The
    // wall-clock figures go to timing.json, which is all that may differ.
    let runs: [&[&str]; 3] = [
        &[
            "weeds",
            "--rows",
            "2",
            "--trees-per-row",
            "3",
            "--grid",
            "32",
        ],
        &["trial", "--duration-s", "30"],
        &["shift", "--store-seeds", "2", "--quota", "200"],
    ];
    for args in runs {
        let reports: Vec<Vec<u8>> = (0..2)
            .map(|k| {
                let out = scratch(&format!("same-seed-{}-{k}", args[0]));
                let mut all = vec!["simulate"];
                all.extend_from_slice(args);
                all.extend_from_slice(&["--out", out.to_str().unwrap()]);
                let o = grovemap(&all);
                assert!(o.status.success(), "{args:?}: {}", stderr(&o));
                assert!(json(&out.join("timing.json"))["wall_s"].as_f64().unwrap() >= 0.0);
                let report = std::fs::read(out.join("report.json")).unwrap();
                assert!(
                    !String::from_utf8_lossy(&report).contains("wall_s"),
                    "{args:?}"
                );
                report
            })
            .collect();
        assert!(reports[0] == reports[1], "{args:?}: report.json differs");
    }
}

#[test]
fn a_coverage_run_longer_than_a_simulated_day_is_refused_up_front() {
    let out = scratch("coverage-day");
    refused_up_front(
        &[
            "simulate",
            "coverage",
            "--passes-busy",
            "1000000",
            "--out",
            out.to_str().unwrap(),
        ],
        &["--passes-busy 1000000", "more than the 86400 s"],
    );
}

#[test]
fn the_store_seed_redraws_the_stored_observations_of_the_same_world() {
    let run = |store_seed: &str| {
        let out = scratch(&format!("store-seed-{store_seed}"));
        let o = grovemap(&[
            "simulate",
            "weeds",
            "--rows",
            "2",
            "--trees-per-row",
            "3",
            "--grid",
            "32",
            "--quota",
            "200",
            "--store-seed",
            store_seed,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(
            json(&out.join("report.json"))["parameters"]["store_seed"].as_u64(),
            Some(store_seed.parse().unwrap())
        );
        // The map files keep the grove and the classifier (pictures draw the trees, and
        // `map --append` classifies later logs alike).
        let map = out.join("weeds_bounded.grovemap");
        let info = grovemap(&["info", map.to_str().unwrap()]);
        let info = stdout(&info);
        assert!(
            info.contains("grove: regular, 2 rows x 3 places")
                && info.contains("classifier: hits within delta 0.5 m"),
            "{info}"
        );
        (
            std::fs::read(out.join("observations.npy")).unwrap(),
            std::fs::read(out.join("weeds_bounded.grovemap")).unwrap(),
        )
    };
    let (world_a, bounded_a) = run("1");
    let (world_b, bounded_b) = run("2");
    assert!(world_a == world_b, "the world changed with the store seed");
    assert!(bounded_a != bounded_b, "the store seed changed nothing");
}
