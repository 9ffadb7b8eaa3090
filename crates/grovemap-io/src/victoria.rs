//! The Victoria Park dataset (ACFR, Guivant and Nebot): dead reckoning, GPS and per-scan tree
//! detections, on one time base.
//!
//! Time base (the dataset README): the `.mat`/`.csv` files count integer milliseconds on the
//! logger clock; the ASCII files (`DRS.txt`, `GPS.txt`, `Sensors_manager.txt`) and
//! `tree_detections.dat` count seconds since the first GPS record, which is at
//! [`LOGGER_TIME_ORIGIN_MS`] = 20967 ms. Every reader here returns seconds on the ASCII base,
//! `t_s = (time_ms - 20967) / 1000`.
//!
//! Formats:
//! - `aa3_dr.csv`: header `time_ms,speed_mps,steering_rad`, 40 Hz (the rear-left wheel
//!   encoder speed and the front steering angle).
//! - `DRS.txt`: `time_s speed_mps steering_rad`, whitespace separated (the ASCII release; 4 s
//!   shorter and re-calibrated steering, so `aa3_dr.csv` is preferred).
//! - `aa3_gpsx.csv`: header `time_ms,Lo_m,La_m` (east, north in a local frame, metres).
//! - `tree_detections.dat`: `time_s range_m bearing_rad diameter_m`, one row per tree, rows of
//!   a scan share the time; the bearing is the laser's own angle in the paper's convention
//!   (0 right, `pi/2` ahead, `pi` left), the range runs from the laser to the trunk centre
//!   (ACFR's `detectTreesI16` adds half the diameter to the surface range).

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The logger-clock time of the first GPS record, milliseconds: the origin of the ASCII time
/// base.
pub const LOGGER_TIME_ORIGIN_MS: f64 = 20967.0;

/// Logger milliseconds to seconds since the first GPS record.
pub fn logger_ms_to_s(time_ms: f64) -> f64 {
    (time_ms - LOGGER_TIME_ORIGIN_MS) / 1000.0
}

/// One dead-reckoning record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadReckoning {
    /// Seconds since the first GPS record.
    pub t_s: f64,
    /// Rear-left wheel encoder speed, metres per second.
    pub speed_mps: f64,
    /// Front wheel steering angle, radians, positive to the left.
    pub steering_rad: f64,
}

/// One GPS fix in the dataset's local tangent frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsFix {
    /// Seconds since the first GPS record.
    pub t_s: f64,
    /// East (`Lo_m`), metres.
    pub east_m: f64,
    /// North (`La_m`), metres.
    pub north_m: f64,
}

/// One tree detected in a laser scan, as the file gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawTreeDetection {
    /// From the laser to the trunk centre, metres.
    pub range_m: f64,
    /// The laser's scan angle, paper convention (0 right, `pi/2` ahead, `pi` left), radians.
    pub bearing_rad: f64,
    /// Trunk diameter, metres.
    pub diameter_m: f64,
}

/// The trees detected in one laser scan.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectionScan {
    /// Seconds since the first GPS record.
    pub t_s: f64,
    /// The detections, in file order.
    pub trees: Vec<RawTreeDetection>,
}

/// The dataset as read from a directory.
#[derive(Debug, Clone, PartialEq)]
pub struct VictoriaPark {
    /// Dead reckoning, time ordered.
    pub dead_reckoning: Vec<DeadReckoning>,
    /// Which file the dead reckoning came from.
    pub dead_reckoning_file: PathBuf,
    /// GPS fixes, time ordered (all of them; see [`valid_gps_fixes`]).
    pub gps: Vec<GpsFix>,
    /// Scans with at least one tree, time ordered.
    pub scans: Vec<DetectionScan>,
}

/// Reads `aa3_dr.csv` (or, if absent, `DRS.txt`), `aa3_gpsx.csv` and `tree_detections.dat`
/// from `dir`.
///
/// Errors: [`Error::UnusableLog`] when `dir` holds none of the dataset's files (naming them,
/// and a `victoria-park` directory inside it if there is one); [`Error::Io`] naming the file
/// that cannot be read; [`Error::Record`] naming the file and line of a record that cannot be
/// understood.
pub fn read_victoria_park(dir: &Path) -> Result<VictoriaPark> {
    const FILES: [&str; 4] = [
        "aa3_dr.csv",
        "DRS.txt",
        "aa3_gpsx.csv",
        "tree_detections.dat",
    ];
    if dir.is_dir() && !FILES.iter().any(|f| dir.join(f).exists()) {
        let inside = dir.join("victoria-park");
        let hint = if inside.is_dir() {
            format!("; the dataset may be in {}", inside.display())
        } else {
            String::new()
        };
        return Err(Error::UnusableLog {
            message: format!(
                "not the Victoria Park dataset's directory: none of aa3_dr.csv (or DRS.txt), \
                 aa3_gpsx.csv and tree_detections.dat is in it{hint}"
            ),
            path: dir.to_path_buf(),
        });
    }
    let csv = dir.join("aa3_dr.csv");
    let (dead_reckoning, dead_reckoning_file) = if csv.exists() {
        (parse_dr_csv(&read(&csv)?, &csv)?, csv)
    } else {
        let txt = dir.join("DRS.txt");
        (parse_drs_txt(&read(&txt)?, &txt)?, txt)
    };
    let gps_path = dir.join("aa3_gpsx.csv");
    let gps = parse_gps_csv(&read(&gps_path)?, &gps_path)?;
    let det_path = dir.join("tree_detections.dat");
    let scans = parse_tree_detections(&read(&det_path)?, &det_path)?;
    Ok(VictoriaPark {
        dead_reckoning,
        dead_reckoning_file,
        gps,
        scans,
    })
}

fn read(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|source| Error::Io {
        action: "reading",
        source,
        path: path.to_path_buf(),
    })
}

/// Splits `text` into numbered records of exactly `n` finite numbers, skipping blank lines,
/// `#` comments and (if `header` names it) a first line equal to the header.
fn records<'a>(
    text: &'a str,
    path: &'a Path,
    n: usize,
    sep: Option<char>,
    header: Option<&'a str>,
    names: &'a [&'a str],
) -> impl Iterator<Item = Result<(usize, [f64; 4])>> + 'a {
    let mut first = true;
    text.lines().enumerate().filter_map(move |(k, raw)| {
        let line = k + 1;
        let s = raw.trim();
        if s.is_empty() || s.starts_with('#') {
            return None;
        }
        if std::mem::take(&mut first)
            && let Some(h) = header
        {
            if s.replace(' ', "") == h {
                return None;
            }
            return Some(Err(record(
                path,
                line,
                format!("expected the header {h:?}, found {s:?}"),
            )));
        }
        let fields: Vec<&str> = match sep {
            Some(c) => s.split(c).map(str::trim).collect(),
            None => s.split_whitespace().collect(),
        };
        if fields.len() != n {
            return Some(Err(record(
                path,
                line,
                format!(
                    "expected {n} fields ({}), found {}",
                    names.join(", "),
                    fields.len()
                ),
            )));
        }
        let mut v = [0.0; 4];
        for (i, f) in fields.iter().enumerate() {
            match f.parse::<f64>() {
                Ok(x) if x.is_finite() => v[i] = x,
                Ok(x) => {
                    return Some(Err(record(
                        path,
                        line,
                        format!(
                            "field {} ({}) is {x}, expected a finite number",
                            i + 1,
                            names[i]
                        ),
                    )));
                }
                Err(_) => {
                    return Some(Err(record(
                        path,
                        line,
                        format!("field {} ({}) is not a number: {f:?}", i + 1, names[i]),
                    )));
                }
            }
        }
        Some(Ok((line, v)))
    })
}

fn record(path: &Path, line: usize, message: String) -> Error {
    Error::Record {
        line,
        message,
        path: path.to_path_buf(),
    }
}

/// Checks that times do not go backwards.
fn ordered(path: &Path, line: usize, prev: Option<f64>, t: f64) -> Result<()> {
    match prev {
        Some(p) if t < p => Err(record(
            path,
            line,
            format!("time {t} s is before the previous record's {p} s"),
        )),
        _ => Ok(()),
    }
}

/// Parses `aa3_dr.csv` text (`time_ms,speed_mps,steering_rad` with that header). `path` only
/// names the source in errors.
///
/// ```
/// let dr = grovemap_io::victoria::parse_dr_csv("time_ms,speed_mps,steering_rad\n21940,0,-0.003\n21965,1.5,0.01\n", "-".as_ref())?;
/// assert_eq!(dr.len(), 2);
/// assert!((dr[0].t_s - 0.973).abs() < 1e-12);
/// # Ok::<(), grovemap_io::Error>(())
/// ```
pub fn parse_dr_csv(text: &str, path: &Path) -> Result<Vec<DeadReckoning>> {
    let names = ["time_ms", "speed_mps", "steering_rad"];
    let mut out = Vec::new();
    let mut prev = None;
    for r in records(
        text,
        path,
        3,
        Some(','),
        Some("time_ms,speed_mps,steering_rad"),
        &names,
    ) {
        let (line, v) = r?;
        let t_s = logger_ms_to_s(v[0]);
        ordered(path, line, prev, t_s)?;
        prev = Some(t_s);
        out.push(DeadReckoning {
            t_s,
            speed_mps: v[1],
            steering_rad: v[2],
        });
    }
    Ok(out)
}

/// Parses `DRS.txt` text (`time_s speed_mps steering_rad`, whitespace separated, no header).
pub fn parse_drs_txt(text: &str, path: &Path) -> Result<Vec<DeadReckoning>> {
    let names = ["time_s", "speed_mps", "steering_rad"];
    let mut out = Vec::new();
    let mut prev = None;
    for r in records(text, path, 3, None, None, &names) {
        let (line, v) = r?;
        ordered(path, line, prev, v[0])?;
        prev = Some(v[0]);
        out.push(DeadReckoning {
            t_s: v[0],
            speed_mps: v[1],
            steering_rad: v[2],
        });
    }
    Ok(out)
}

/// Parses `aa3_gpsx.csv` text (`time_ms,Lo_m,La_m` with that header).
pub fn parse_gps_csv(text: &str, path: &Path) -> Result<Vec<GpsFix>> {
    let names = ["time_ms", "Lo_m", "La_m"];
    let mut out = Vec::new();
    let mut prev = None;
    for r in records(text, path, 3, Some(','), Some("time_ms,Lo_m,La_m"), &names) {
        let (line, v) = r?;
        let t_s = logger_ms_to_s(v[0]);
        ordered(path, line, prev, t_s)?;
        prev = Some(t_s);
        out.push(GpsFix {
            t_s,
            east_m: v[1],
            north_m: v[2],
        });
    }
    Ok(out)
}

/// Parses `tree_detections.dat` text (`time_s range_m bearing_rad diameter_m`), grouping rows
/// with the same time into one scan.
///
/// Errors: [`Error::Record`] for a malformed row, a time that goes backwards, a range that is
/// not positive, or a bearing outside `[0, pi]`.
///
/// ```
/// let text = "0.852 20.46 0.885 0.354\n0.852 29.59 1.021 0.257\n1.066 20.3 0.88 0.35\n";
/// let scans = grovemap_io::victoria::parse_tree_detections(text, "-".as_ref())?;
/// assert_eq!((scans.len(), scans[0].trees.len()), (2, 2));
/// # Ok::<(), grovemap_io::Error>(())
/// ```
pub fn parse_tree_detections(text: &str, path: &Path) -> Result<Vec<DetectionScan>> {
    let names = ["time_s", "range_m", "bearing_rad", "diameter_m"];
    let mut out: Vec<DetectionScan> = Vec::new();
    for r in records(text, path, 4, None, None, &names) {
        let (line, v) = r?;
        ordered(path, line, out.last().map(|s| s.t_s), v[0])?;
        if v[1] <= 0.0 {
            return Err(record(
                path,
                line,
                format!("range {} m is not positive", v[1]),
            ));
        }
        if !(0.0..=std::f64::consts::PI + 1e-9).contains(&v[2]) {
            return Err(record(
                path,
                line,
                format!("bearing {} rad is outside [0, pi]", v[2]),
            ));
        }
        let tree = RawTreeDetection {
            range_m: v[1],
            bearing_rad: v[2],
            diameter_m: v[3],
        };
        match out.last_mut() {
            Some(s) if s.t_s == v[0] => s.trees.push(tree),
            _ => out.push(DetectionScan {
                t_s: v[0],
                trees: vec![tree],
            }),
        }
    }
    Ok(out)
}

/// The GPS fixes fit to compare against: the receiver "was failing, it is possible to see
/// jumps" (ACFR). Two fixes are *consistent* when they are at most 2 s apart and within
/// `max_speed_mps * dt + 1 m` of each other. A fix is kept when it is consistent with the fix
/// before it or the one after it (in file order): a jump away and back drops the one fix that
/// jumped, and an isolated fix between gaps is dropped. `O(n)`.
///
/// ```
/// use grovemap_io::victoria::{GpsFix, valid_gps_fixes};
/// let f = |t_s, east_m| GpsFix { t_s, east_m, north_m: 0.0 };
/// let fixes = [f(0.0, 0.0), f(0.2, 0.5), f(0.4, 9.0), f(0.6, 1.5), f(0.8, 2.0), f(9.0, 50.0)];
/// let kept = valid_gps_fixes(&fixes, 8.0);
/// assert_eq!(kept.len(), 4); // the 9 m jump and the isolated last fix are dropped
/// ```
pub fn valid_gps_fixes(fixes: &[GpsFix], max_speed_mps: f64) -> Vec<GpsFix> {
    let consistent = |a: &GpsFix, b: &GpsFix| {
        let dt = (b.t_s - a.t_s).abs();
        let d = (b.east_m - a.east_m).hypot(b.north_m - a.north_m);
        dt <= 2.0 && d <= max_speed_mps * dt + 1.0
    };
    (0..fixes.len())
        .filter(|&i| {
            (i > 0 && consistent(&fixes[i - 1], &fixes[i]))
                || fixes.get(i + 1).is_some_and(|n| consistent(&fixes[i], n))
        })
        .map(|i| fixes[i])
        .collect()
}

/// The start pose some public implementations use, aligned with the first GPS fix (dataset
/// README): `(-67.6493, -41.7142)` m, heading 35.5 degrees, in the GPS frame.
pub const START_POSE: grovemap::Pose2 =
    grovemap::Pose2::new(-67.6493, -41.7142, 35.5 * std::f64::consts::PI / 180.0);

impl VictoriaPark {
    /// The dead reckoning as `(t_s, control)` for [`grovemap::slam::AckermannModel`].
    pub fn controls(&self) -> Vec<(f64, grovemap::slam::AckermannControl)> {
        self.dead_reckoning
            .iter()
            .map(|d| {
                (
                    d.t_s,
                    grovemap::slam::AckermannControl {
                        speed_mps: d.speed_mps,
                        steering_rad: d.steering_rad,
                    },
                )
            })
            .collect()
    }

    /// The detections as `(t_s, detections)` for [`grovemap::slam::replay`]: bearings turned
    /// from the laser's convention (0 right) to the vehicle's (0 ahead, `bearing - pi/2`),
    /// with covariance `diag(range_sd_m^2, bearing_sd_rad^2)`.
    pub fn detections(
        &self,
        range_sd_m: f64,
        bearing_sd_rad: f64,
    ) -> Vec<(f64, Vec<grovemap::slam::TreeDetection>)> {
        use grovemap::slam::{RangeBearing, TreeDetection};
        self.scans
            .iter()
            .map(|s| {
                let dets = s
                    .trees
                    .iter()
                    .map(|t| {
                        TreeDetection::new(
                            RangeBearing {
                                range_m: t.range_m,
                                bearing_rad: t.bearing_rad - std::f64::consts::FRAC_PI_2,
                            },
                            range_sd_m,
                            bearing_sd_rad,
                            t.diameter_m,
                        )
                    })
                    .collect();
                (s.t_s, dets)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_directory_without_the_dataset_says_so_and_where_it_may_be() {
        let dir = std::env::temp_dir().join(format!("grovemap-vp-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("victoria-park")).unwrap();
        let e = read_victoria_park(&dir).unwrap_err().to_string();
        assert!(
            e.contains("not the Victoria Park dataset's directory")
                && e.contains(&format!(
                    "may be in {}",
                    dir.join("victoria-park").display()
                )),
            "{e}"
        );
        // With one of the files, the error names the missing one instead.
        std::fs::write(dir.join("DRS.txt"), "").unwrap();
        let e = read_victoria_park(&dir).unwrap_err().to_string();
        assert!(!e.contains("not the Victoria Park"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn errors_name_file_and_line() {
        let p = Path::new("aa3_dr.csv");
        let e = parse_dr_csv("time_ms,speed_mps,steering_rad\n21940,0,0\n21965,x,0\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("aa3_dr.csv:3: field 2 (speed_mps)"), "{e}");
        let e = parse_dr_csv("t,v,s\n", p).unwrap_err().to_string();
        assert!(e.contains("aa3_dr.csv:1: expected the header"), "{e}");
        let e = parse_tree_detections("1.0 2.0 0.5 0.3\n0.5 2.0 0.5 0.3\n", Path::new("d.dat"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("d.dat:2: time 0.5 s is before"), "{e}");
        let e = parse_tree_detections("1.0 2.0 4.5 0.3\n", Path::new("d.dat"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("outside [0, pi]"), "{e}");
        let e = parse_gps_csv("time_ms,Lo_m,La_m\n20967,1,2,3\n", Path::new("g.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("g.csv:2: expected 3 fields"), "{e}");
        let drs = parse_drs_txt("0.973\t 0.000\t-0.0011\n", Path::new("DRS.txt")).unwrap();
        assert_eq!(drs[0].t_s, 0.973);
        let gps = parse_gps_csv("time_ms,Lo_m,La_m\n20967,-67.6,-41.7\n", Path::new("g")).unwrap();
        assert_eq!(gps[0].t_s, 0.0);
    }
}
