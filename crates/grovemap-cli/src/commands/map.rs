//! `grovemap map`: a real robot log in, a map file out.
//!
//! Each scan is projected from its pose with a [`ScanGeometry`] (built once per sensor; the
//! invalid returns are dropped and counted per reason, never stored), classified against the
//! grove when one is given (hits on trees are structure), and its out-of-structure hits go to
//! the bounded store as one sampling period (Algorithm 1). Pedestrian files carry no laser:
//! the people seen at one time (one frame) form a period, whatever the file's order (the
//! Edinburgh Forum file is sorted by track), so their rows are held until the end of the file
//! and offered frame by frame in time order (a pedestrian file is small next to a laser log).
//! The map file is written atomically at the end, so an error on the way (a log that proves
//! unusable included: nothing to map, or mostly unreadable lines) leaves any previous file
//! untouched.
//!
//! With a grove, SLAM runs by default (`--slam`, [`GroveSlam`]): the EKF starts from the
//! grove at the log's first pose, and each scan's out-of-structure hits are placed with the
//! corrected pose and classified against the corrected trees (issue 7 section 2: "runs SLAM
//! where the grove or trees allow"). `--slam false` uses the log's poses as they are.
//!
//! `--append` loads the map in `--out` and continues its store: the acceptance probability
//! `p`, the stored count, the periods and the generator state carry on. With `alpha = 1` the
//! store keeps, after any number of runs, every observation ever offered with the same
//! probability `C / N_total`: the test a new period faces is the `p` the earlier runs left,
//! exactly as if the logs had been one long log (a saved and restored store continues bit for
//! bit). Starting a fresh store each day instead would make a day's few observations as
//! heavy as the whole past. The appended hits are classified against the map's stored grove
//! (`--grove` may be left out; a different one is refused, as a grove on a map built without
//! one is: the earlier hits were classified otherwise) with the map's stored delta (a
//! different `--delta` is refused; a map written before the delta was stored needs it
//! given), and a map with a looks store keeps
//! recording looks (`--no-looks` is refused: it would delete the effort layers).

use std::time::Instant;

use anyhow::{Context as _, Result, bail};
use grovemap::kde::GridSpec;
use grovemap::slam::{GroveSlam, GroveSlamConfig};
use grovemap::{
    Accuracy, BandwidthChoice, ClassifiedScan, DropCounts, Grove, NearestTree as _,
    ObjectClassifier, ObjectMap, Observation, Pose2, ScanGeometry, ScanPoints,
};
use grovemap_io::{
    LogFormat, LogOptions, LogReader, LogRecord, LogReport, PeopleByFrame, ScanRecord, read_grove,
    save_map,
};

use super::human_bytes;
use crate::cli::MapArgs;
use crate::console::outln;
use crate::parse;

/// The default kernel bandwidth of a map built from a log, metres.
const DEFAULT_BANDWIDTH: &str = "0.2,0.2";

pub(super) fn format(s: &str) -> Result<LogFormat> {
    Ok(match s.to_ascii_lowercase().as_str() {
        "carmen" => LogFormat::Carmen,
        "csv" => LogFormat::ScanCsv,
        "pedestrians" | "people" => LogFormat::Pedestrians,
        "mcap" | "bag" => LogFormat::Mcap,
        "db3" | "sqlite3" => LogFormat::Db3,
        _ => bail!(
            "--format {s:?}: expected \"carmen\", \"csv\", \"pedestrians\", \"mcap\" or \"db3\""
        ),
    })
}

/// The grove to classify against, with its classifier: `--grove` (TOML or a CSV of trees),
/// or with `--append` the grove `map` holds (a `--grove` that differs from it is refused).
fn grove(a: &MapArgs, map: &ObjectMap) -> Result<Option<(Grove, ObjectClassifier)>> {
    let given = match &a.grove {
        Some(path) => Some(read_grove(path, a.trunk_radius)?),
        None => None,
    };
    let grove = if a.append {
        appended_grove(a, given, map.grove())?
    } else {
        given
    };
    let Some(grove) = grove else {
        if let Some(d) = a.delta {
            crate::console::warnln!(
                "--delta {d} has no effect: there is no grove (--grove), so no hit is classified \
                 as a tree hit"
            );
        }
        return Ok(None);
    };
    let classifier = if a.append {
        appended_classifier(a, map.classifier())?
    } else {
        ObjectClassifier::new(a.delta.unwrap_or(DEFAULT_DELTA_M)).context("--delta")?
    };
    Ok(Some((grove, classifier)))
}

/// The default `--delta`, metres.
const DEFAULT_DELTA_M: f64 = 0.3;

/// The classifier of an `--append` run with a grove: the stored one; a `--delta` must be its
/// delta. A map of a grovemap that did not store it needs `--delta` (the one its earlier logs
/// were mapped with), which it then keeps.
fn appended_classifier(a: &MapArgs, stored: Option<ObjectClassifier>) -> Result<ObjectClassifier> {
    let out = a.out.display();
    match (stored, a.delta) {
        (Some(c), None) => Ok(c),
        (Some(c), Some(d)) if d == c.delta_m() => Ok(c),
        (Some(c), Some(d)) => bail!(
            "--delta {d} differs from the delta {} m the hits in {out} were classified with: \
             leave out --delta to classify as before, or build a new map (without --append) \
             from all the logs with --delta {d}",
            c.delta_m()
        ),
        (None, Some(d)) => ObjectClassifier::new(d).context("--delta"),
        (None, None) => bail!(
            "{out} does not record the delta its hits were classified with (an older grovemap \
             wrote it, or `grovemap demo`, whose synthetic hits are not classified): give --delta, the one its earlier logs were mapped with (the default \
             was {DEFAULT_DELTA_M}); the map then keeps it"
        ),
    }
}

/// The grove of an `--append` run: the stored one; a `--grove` must be the same trees.
fn appended_grove(
    a: &MapArgs,
    given: Option<Grove>,
    stored: Option<&Grove>,
) -> Result<Option<Grove>> {
    let describe = |g: &Grove| {
        format!(
            "{} trees, trunk radius {} m",
            g.tree_count(),
            g.trunk_radius_m()
        )
    };
    let (out, path) = (
        a.out.display(),
        a.grove.as_deref().unwrap_or("-".as_ref()).display(),
    );
    Ok(match (given, stored) {
        (None, stored) => stored.cloned(),
        (Some(g), Some(s)) => {
            if g.trunk_radius_m() != s.trunk_radius_m() || g.positions() != s.positions() {
                bail!(
                    "--grove {path} ({}) differs from the grove stored in {out} ({}): \
                     leave out --grove to classify against the stored grove, or build a new map \
                     (without --append) from all the logs with the new grove",
                    describe(&g),
                    describe(s)
                );
            }
            Some(g)
        }
        (Some(g), None) => bail!(
            "--grove {path} ({}) with --append, but {out} holds no grove: its earlier hits were \
             not classified against trees, and mixing them with classified ones would make a \
             map that is neither; leave out --grove, or build a new map (without --append) from \
             all the logs with --grove",
            describe(&g)
        ),
    })
}

/// The --grove path, for messages (an appended map's own grove when none is given).
fn g_path(a: &MapArgs) -> String {
    a.grove.as_ref().map_or_else(
        || format!("(stored in {})", a.out.display()),
        |p| p.display().to_string(),
    )
}

/// What identifies a file's version: device, inode, length and modification time (a save
/// replaces the file, so a new inode; an edit in place changes the length or the time).
fn file_identity(path: &std::path::Path) -> Option<(u64, u64, u64, i64, i64)> {
    use std::os::unix::fs::MetadataExt as _;
    let m = std::fs::metadata(path).ok()?;
    Some((m.dev(), m.ino(), m.size(), m.mtime(), m.mtime_nsec()))
}

/// The map to fill: a new one from the store settings, or the one in `--out` with --append.
fn start_map(a: &MapArgs) -> Result<ObjectMap> {
    let bandwidth = a.bandwidth.as_deref().map(parse::bandwidth).transpose()?;
    if a.append {
        // The map is read from --out and replaced there: standard output or a pipe has no
        // map to read (and reading it would wait for ever).
        anyhow::ensure!(
            std::fs::metadata(&a.out).is_ok_and(|m| m.is_file()),
            "--append needs an existing map file in --out, and {} is {}",
            a.out.display(),
            if a.out.exists() {
                "not a regular file (standard output, a pipe or a device)"
            } else {
                "not there"
            }
        );
        let (map, skipped) = super::load_map_and_skipped(&a.out)
            .context("--append needs an existing map in --out")?;
        // Sections a newer grovemap wrote would be lost on saving: refuse rather than drop.
        if !skipped.is_empty() {
            bail!(
                "{} holds sections this grovemap does not know ({}), written by a newer one: \
                 appending would save the map without them; append with the grovemap that \
                 wrote it",
                a.out.display(),
                skipped.join(", ")
            );
        }
        if a.looks.no_looks && map.looks().is_some() {
            bail!(
                "--no-looks with --append: {} records looks (observation effort), and dropping \
                 them would delete its effort, presence and confidence layers; leave out \
                 --no-looks to keep recording them, or build a new map without --append",
                a.out.display()
            );
        }
        if map.looks().is_none() && !a.looks.no_looks {
            eprintln!(
                "note: {} records no looks; none are added (effort from this log alone would \
                 not match the hits of the earlier ones)",
                a.out.display()
            );
        }
        return Ok(match bandwidth {
            Some(b) => map.with_bandwidth(b),
            None => map,
        });
    }
    let bandwidth = match bandwidth {
        Some(b) => b,
        None => parse::bandwidth(DEFAULT_BANDWIDTH)?,
    };
    let cell_m = match bandwidth {
        BandwidthChoice::Fixed(b) => (Accuracy::default().radius() * b.hx().max(b.hy())).max(1e-3),
        BandwidthChoice::Rule(_) => grovemap::store::DEFAULT_CELL_M,
    };
    let map = ObjectMap::new(parse::store(&a.store, cell_m)?, bandwidth);
    Ok(
        match parse::looks(&a.looks, &a.store, cell_m, a.scan_period)? {
            Some(looks) => map.with_looks(looks),
            None => map,
        },
    )
}

/// What the run did beyond the reader's report.
#[derive(Debug, Default)]
struct Tally {
    scans_used: u64,
    scans_without_pose: u64,
    scans_bad_geometry: u64,
    valid_returns: u64,
    tree_hits: u64,
    dropped: DropCounts,
    offered: u64,
    rejected_by_store: u64,
    /// The first observation the store rejected: its line (0 for a pedestrian frame), time
    /// and the store's reason.
    first_rejection: Option<(u64, f64, String)>,
    periods: u64,
    looks_offered: u64,
    /// Looks the store of looks refused (beyond its frame, as for hits).
    looks_rejected: u64,
    /// Scans that would have made more looks than one scan may ([`grovemap::Error::TooManyLooks`]):
    /// their hits are used, their looks not; and the first one's message.
    scans_without_looks: u64,
    first_without_looks: Option<String>,
    /// The earliest and latest time of the observations offered, seconds.
    times_s: Option<(f64, f64)>,
    /// The smallest and largest maximum range of the scans used, metres (from the log, or
    /// `--range-max`): where returns count as "no return" and looks end.
    range_max_m: Option<(f64, f64)>,
}

/// Per-run state: the scanner geometry (rebuilt only when a scan's metadata changes), the
/// latest odometry pose, reusable buffers.
struct Ingest<'a> {
    map: &'a mut ObjectMap,
    grove: Option<(Grove, ObjectClassifier)>,
    /// SLAM from the grove (`--slam`, on by default with a grove).
    slam: Option<GroveSlam>,
    geometry: Option<(ScanRecord, ScanGeometry)>,
    last_pose: Option<Pose2>,
    points: ScanPoints,
    classified: ClassifiedScan,
    batch: Vec<Observation>,
    /// The people of a pedestrian file by frame time, offered in time order at the end.
    people: PeopleByFrame,
    tally: Tally,
    /// The log, and whether it is a bag (whose records are messages, not lines), for warnings.
    input: &'a std::path::Path,
    is_bag: bool,
}

impl Ingest<'_> {
    /// Record `line` as errors name it under the log's name: `line 12` or `message 12`.
    fn record(&self, line: u64) -> String {
        if self.is_bag {
            format!("message {line}")
        } else {
            format!("line {line}")
        }
    }

    /// Where record `line` is, for a warning: `log.csv:12` or `run.mcap: message 12`.
    fn at(&self, line: u64) -> String {
        if self.is_bag {
            format!("{}: {}", self.input.display(), self.record(line))
        } else {
            format!("{}:{line}", self.input.display())
        }
    }
}

impl Ingest<'_> {
    fn offer(&mut self, line: u64) {
        if self.batch.is_empty() {
            return;
        }
        let r = self.map.insert_batch(&self.batch);
        self.tally.offered += r.offered as u64;
        self.tally.rejected_by_store += r.invalid as u64;
        for o in &self.batch {
            let (lo, hi) = self.tally.times_s.unwrap_or((o.time_s, o.time_s));
            self.tally.times_s = Some((lo.min(o.time_s), hi.max(o.time_s)));
        }
        if self.tally.first_rejection.is_none()
            && let Some(e) = r.errors.first()
        {
            let t = self.batch.get(e.index).map_or(f64::NAN, |o| o.time_s);
            self.tally.first_rejection = Some((line, t, e.error.to_string()));
        }
        self.tally.periods += 1;
        self.batch.clear();
    }

    /// Offers the people held so far, one period per frame time, in time order.
    fn offer_people(&mut self) {
        for (_, people) in std::mem::take(&mut self.people).into_frames() {
            self.batch = people;
            self.offer(0);
        }
    }

    fn scan(&mut self, scan: ScanRecord) -> Result<()> {
        let Some(pose) = scan.pose.or(self.last_pose) else {
            self.tally.scans_without_pose += 1;
            return Ok(());
        };
        let reuse = self
            .geometry
            .as_ref()
            .is_some_and(|(key, _)| key.same_geometry(&scan));
        if !reuse {
            match scan.geometry() {
                Ok(g) => {
                    let key = ScanRecord {
                        ranges_m: vec![0.0; scan.ranges_m.len()],
                        ..scan.clone()
                    };
                    self.geometry = Some((key, g));
                }
                Err(e) => {
                    eprintln!("warning: {}: scan skipped: {e}", self.at(scan.line));
                    self.tally.scans_bad_geometry += 1;
                    return Ok(());
                }
            }
        }
        let Some((_, geometry)) = &self.geometry else {
            return Ok(());
        };
        let at = self.record(scan.line);
        let dropped = match (&self.grove, &mut self.slam) {
            (Some(_), Some(slam)) => {
                slam.process(geometry, &scan.ranges_m, scan.stamp_s, pose)
                    .with_context(|| format!("{at}: SLAM"))?;
                let corrected = slam.corrected_scan();
                self.tally.tree_hits += corrected.trees().len() as u64;
                self.batch.extend_from_slice(corrected.objects());
                *corrected.dropped()
            }
            (Some((trees, classifier)), None) => {
                classifier.classify_into(
                    geometry,
                    &scan.ranges_m,
                    scan.stamp_s,
                    pose,
                    trees,
                    &mut self.classified,
                )?;
                self.tally.tree_hits += self.classified.trees().len() as u64;
                self.batch.extend_from_slice(self.classified.objects());
                *self.classified.dropped()
            }
            (None, _) => {
                geometry.project_into(&scan.ranges_m, pose, &mut self.points)?;
                self.batch.extend(
                    self.points
                        .points()
                        .iter()
                        .map(|b| Observation::new(b.p_world.x, b.p_world.y, scan.stamp_s)),
                );
                *self.points.dropped()
            }
        };
        // Looks along the free part of each beam, from the pose the hits were placed with.
        let look_pose = self.slam.as_ref().and_then(GroveSlam::pose).unwrap_or(pose);
        if let Some(looks) = self.map.looks_mut() {
            match looks.record_scan(geometry, &scan.ranges_m, look_pose, scan.stamp_s) {
                Ok(r) => {
                    self.tally.looks_offered += (r.offered - r.invalid) as u64;
                    self.tally.looks_rejected += r.invalid as u64;
                }
                // One absurd scan (millions of beams, a range far beyond any laser's) records
                // no looks; its hits count, and the rest of the log goes on.
                Err(e @ grovemap::Error::TooManyLooks { .. }) => {
                    self.tally.scans_without_looks += 1;
                    if self.tally.first_without_looks.is_none() {
                        self.tally.first_without_looks = Some(format!(
                            "{}: {e} (maximum range {} m; --looks-per-m, --range-max)",
                            self.at(scan.line),
                            super::query::coord(geometry.range_max_m())
                        ));
                    }
                }
                Err(e) => {
                    return Err(e).with_context(|| {
                        format!(
                            "{}: the looks of a scan with maximum range {} m (--looks-per-m, --range-max or --no-looks)",
                            self.record(scan.line),
                            super::query::coord(geometry.range_max_m())
                        )
                    });
                }
            }
        }
        let d = &mut self.tally.dropped;
        d.nan += dropped.nan;
        d.infinite += dropped.infinite;
        d.zero += dropped.zero;
        d.below_min += dropped.below_min;
        d.at_or_above_max += dropped.at_or_above_max;
        self.tally.valid_returns += (scan.ranges_m.len() - dropped.total()) as u64;
        self.tally.scans_used += 1;
        let r = geometry.range_max_m();
        self.tally.range_max_m = Some(
            self.tally
                .range_max_m
                .map_or((r, r), |(lo, hi)| (lo.min(r), hi.max(r))),
        );
        self.offer(scan.line);
        Ok(())
    }
}

/// Why a log's scans may have no pose, for a bag: what it needs, and the transforms it has
/// (to name with `--tf-odometry`); empty for other logs.
pub(crate) fn no_pose_hint<R>(
    log: &LogReader<R>,
    tf_odometry: Option<&(String, String)>,
) -> String {
    if !matches!(log.format(), LogFormat::Mcap | LogFormat::Db3) {
        return String::new();
    }
    let seen: Vec<String> = log
        .report()
        .transforms
        .iter()
        .map(|(child, parent)| format!("{parent} -> {child}"))
        .collect();
    let seen = if seen.is_empty() {
        "none".to_owned()
    } else {
        seen.join(", ")
    };
    match tf_odometry {
        Some((parent, child)) => format!(
            "; --tf-odometry {parent},{child}: the bag has no transform {parent} -> {child} on /tf (with the flag, odometry topics are not used; transforms in the bag: {seen})"
        ),
        None => format!(
            "; the bag needs a nav_msgs/msg/Odometry topic or odom -> base_link|base_footprint transforms on /tf; if its odometry frames have other names, give them with --tf-odometry PARENT,CHILD (transforms in the bag: {seen})"
        ),
    }
}

pub fn run(a: &MapArgs) -> Result<()> {
    let format = a.format.as_deref().map(format).transpose()?;
    let mut inputs: Vec<&std::path::Path> = vec![&a.input];
    inputs.extend(a.grove.as_deref());
    grovemap_io::ensure_not_an_input(&a.out, &inputs)?;
    // What can be checked of the outputs is checked before the log is read, not after.
    super::check_output_file("--out", &a.out)?;
    let grid = match &a.grid {
        Some(g) => Some(
            GridSpec::covering(&parse::rect(g)?, a.grid_resolution, 0.0)
                .with_context(|| format!("--grid {g} with {} m cells", a.grid_resolution))?,
        ),
        None => None,
    };
    let options = LogOptions {
        strict: a.strict,
        range_max_m: a.range_max,
        nominal_period_s: a.nominal_period,
        frame_rate_hz: a.frame_rate,
        topic: a.topic.clone(),
        tf_odometry: a.tf_odometry.clone(),
    };
    // The appended map's file as it was read: if another run replaced it meanwhile, saving
    // would silently drop that run's observations.
    let appended_file = a.append.then(|| file_identity(&a.out));
    let mut map = start_map(a)?;
    let grove = grove(a, &map)?;
    let with_grove = grove.is_some();
    let slam = match &grove {
        Some((g, classifier)) if a.slam => {
            let mut config = GroveSlamConfig::ground_robot(g.trunk_radius_m()).context(
                "SLAM needs trees with a positive trunk radius (--trunk-radius, or --slam false)",
            )?;
            config.delta_m = classifier.delta_m();
            Some(
                GroveSlam::new(g.clone(), config)
                    .map_err(|e| anyhow::anyhow!("--grove {}: {e} (--slam false)", g_path(a)))?,
            )
        }
        _ => None,
    };
    let (offered_before, periods_before) = (map.store().offered(), map.store().periods());
    let newest_before = if a.append {
        map.store().newest_time()
    } else {
        None
    };
    let looks_before = map.looks().map_or(0, |l| l.store().offered());
    let mut log = LogReader::open(&a.input, format, options)?;
    if a.frame_rate.is_some() && log.format() != LogFormat::Pedestrians {
        eprintln!(
            "warning: --frame-rate applies to pedestrian files only: ignored for this {} log",
            log.format().name()
        );
    }
    crate::console::warn_bag_options_ignored(
        log.format(),
        a.topic.is_some(),
        a.tf_odometry.is_some(),
    );
    let total_bytes = log.total_bytes().unwrap_or(0);
    let bar = super::progress_bar(
        total_bytes,
        "{spinner} reading [{bar:30}] {binary_bytes}/{binary_total_bytes} ({eta}) {msg}",
    )?;
    let started = Instant::now();
    let mut ingest = Ingest {
        map: &mut map,
        grove,
        slam,
        geometry: None,
        last_pose: None,
        points: ScanPoints::default(),
        classified: ClassifiedScan::default(),
        batch: Vec::new(),
        people: PeopleByFrame::default(),
        tally: Tally::default(),
        input: &a.input,
        is_bag: matches!(log.format(), LogFormat::Mcap | LogFormat::Db3),
    };
    let mut records = 0u64;
    while let Some(record) = log.next() {
        let record = match record {
            Ok(r) => r,
            Err(e) => {
                // The problems that led here (the last error names the file).
                bar.finish_and_clear();
                if !a.strict {
                    warn_problems(log.report());
                }
                return Err(e.into());
            }
        };
        match record {
            LogRecord::Scan(s) => ingest
                .scan(s)
                .with_context(|| a.input.display().to_string())?,
            LogRecord::Odometry(o) => ingest.last_pose = Some(o.pose),
            LogRecord::Person(p) => ingest.people.push(&p),
        }
        records += 1;
        if records.is_multiple_of(256) {
            let secs = started.elapsed().as_secs_f64().max(1e-9);
            let scans = ingest.tally.scans_used;
            bar.set_message(format!("{scans} scans, {:.0} scans/s", scans as f64 / secs));
        }
        if records.is_multiple_of(64) {
            bar.set_position(log.bytes_read());
        }
    }
    ingest.offer_people();
    bar.finish_and_clear();
    let elapsed = started.elapsed().as_secs_f64();
    let tally = std::mem::take(&mut ingest.tally);
    let slam = ingest.slam.take();
    let grove = ingest.grove.take();
    drop(ingest);
    // The map keeps the grove its hits were classified against and how (or the ones it had).
    if let Some((grove, classifier)) = grove {
        map.set_grove(Some(grove));
        map.set_classifier(Some(classifier));
    }
    // Scans, none of them posed: the map would be empty; say why instead of writing it.
    if tally.scans_used == 0 && tally.scans_without_pose > 0 {
        anyhow::bail!(
            "{}: none of its {} scans has a pose, so nothing was mapped and {} was not written{}",
            a.input.display(),
            tally.scans_without_pose,
            a.out.display(),
            no_pose_hint(&log, a.tf_odometry.as_ref())
        );
    }
    // Observations the store refused (beyond its frame's range: 100 km and 1e9 s from the
    // first observation it was offered): said loudly, with where the frame came from; when
    // they are most of the run, the map would show the outlier, not the log: not written.
    if let Some((line, t, why)) = &tally.first_rejection {
        let s = map.store();
        let frame = match (s.origin(), s.time_origin()) {
            (Some(o), Some(t0)) => format!(" at ({:.1}, {:.1}) m, t = {t0} s", o.x, o.y),
            _ => String::new(),
        };
        let at = if *line > 0 {
            format!("line {line} (t = {t} s)")
        } else {
            format!("t = {t} s")
        };
        eprintln!(
            "warning: the store rejected {} of the {} observations offered, the first at {at}: {why}. Its frame is fixed by the first observation it was offered{frame}: an outlier or a clock jump there puts later valid data out of its range",
            tally.rejected_by_store, tally.offered
        );
        if tally.rejected_by_store * 2 > tally.offered {
            summary(a, &log, &tally, &map, elapsed, with_grove);
            anyhow::bail!(
                "{}: the store rejected {} of the {} observations offered (see the warning above), so {} was not written",
                a.input.display(),
                tally.rejected_by_store,
                tally.offered,
                a.out.display()
            );
        }
    }
    // No hit offered, and either no valid return at all (every reading dropped) or nothing
    // for the looks either: the file would hold nothing this run saw (an empty map, or an
    // appended one unchanged); say so instead of writing it. (Valid returns that were all
    // trees, with looks, are a real map: the places seen and found free.)
    let looks_after = map.looks().map_or(0, |l| l.store().offered());
    if map.store().offered() == offered_before
        && (tally.valid_returns == 0 || looks_after == looks_before)
    {
        summary(a, &log, &tally, &map, elapsed, with_grove);
        anyhow::bail!(
            "{}: nothing to map ({}), so {} was not written",
            a.input.display(),
            if tally.valid_returns == 0 {
                "no valid return: see the dropped counts above"
            } else {
                "every valid return was on a tree, and no looks are recorded"
            },
            a.out.display()
        );
    }
    if let Some(spec) = grid {
        map.set_grid(Some(spec));
    }
    if let Some(before) = appended_file
        && before != file_identity(&a.out)
    {
        bail!(
            "{} changed while this run appended to it (another `map --append` to the same file?): \
             not written, as it would drop what the other run added; run this one again on the \
             map as it is now",
            a.out.display()
        );
    }
    save_map(&a.out, &map)?;
    summary(a, &log, &tally, &map, elapsed, with_grove);
    if let Err(e) = map.bandwidth() {
        // A rule (Scott, Silverman) over points with no spread: the file is sound, but every
        // density needs a bandwidth given.
        eprintln!(
            "warning: the map's bandwidth rule gives no bandwidth for its stored points ({e}): render, query and export of {} need --bandwidth HX,HY",
            a.out.display()
        );
    }
    match &slam {
        Some(s) => {
            let landmarks = s.landmarks();
            let seen = landmarks.iter().filter(|l| l.hits > 0).count();
            let prior = landmarks
                .iter()
                .filter(|l| matches!(l.origin, grovemap::slam::LandmarkOrigin::Prior(_)))
                .count();
            outln!("SLAM from the grove: out-of-structure hits placed with the corrected pose");
            super::slam::print_totals(s.totals(), landmarks.len(), prior, seen);
        }
        None if with_grove => outln!("SLAM off (--slam false): hits placed with the log's poses"),
        None => {}
    }
    let s = map.store();
    if a.append {
        outln!(
            "appended: offered {} -> {}, periods {} -> {}",
            offered_before,
            s.offered(),
            periods_before,
            s.periods()
        );
        if let (Some(newest), Some((first, last))) = (newest_before, tally.times_s)
            && first < newest
        {
            warn_appended_times(s.policy(), newest, first, last);
        }
    }
    outln!("wrote {}", a.out.display());
    Ok(())
}

/// Warns that an appended log's observations (`first` .. `last` s) begin before the map's
/// newest one (`newest` s): days appended out of order or on a reset clock are weighed as old
/// under a half-life, and a log appended twice counts every hit twice.
fn warn_appended_times(policy: grovemap::Policy, newest: f64, first: f64, last: f64) {
    let weight = match policy {
        grovemap::Policy::HalfLife { .. } => format!(
            "; under the map's forgetting ({policy}) the store weighs them by their stamps, so those before its newest count as old and most are dropped"
        ),
        _ => String::new(),
    };
    eprintln!(
        "warning: the appended observations ({} .. {} s) begin before the newest one the map held ({} s): a log appended twice, logs appended out of order, or a clock reset? Appending the same log again counts each of its hits twice{weight}",
        super::query::coord(first),
        super::query::coord(last),
        super::query::coord(newest)
    );
}

/// How many kinds of skipped message the summary names.
const MAX_OTHER_SHOWN: usize = 12;

/// The reader's problems as warnings on stderr (the first few in full, then a count).
fn warn_problems(r: &LogReport) {
    for p in &r.problems {
        eprintln!("warning: {p}");
    }
    let shown = r.problems.len() as u64;
    let counted = r.skipped();
    if counted > shown {
        eprintln!("warning: ... and {} more problems", counted - shown);
    }
}

fn summary<R>(
    a: &MapArgs,
    log: &LogReader<R>,
    t: &Tally,
    map: &ObjectMap,
    elapsed_s: f64,
    with_grove: bool,
) {
    let r: &LogReport = log.report();
    warn_problems(r);
    crate::console::warn_clock_glitches(r, &a.input);
    let secs = elapsed_s.max(1e-9);
    let rate = if r.scans > 0 {
        format!(" ({:.0} scans/s)", r.scans as f64 / secs)
    } else if r.people > 0 {
        format!(" ({:.0} rows/s)", r.people as f64 / secs)
    } else {
        String::new()
    };
    outln!(
        "read {} ({}): {} {}, {} in {:.2} s{rate}",
        a.input.display(),
        log.format().name(),
        r.lines,
        match log.format() {
            grovemap_io::LogFormat::Mcap | grovemap_io::LogFormat::Db3 => "messages",
            _ => "lines",
        },
        human_bytes(log.bytes_read() as usize),
        elapsed_s,
    );
    let mut other: Vec<String> = r
        .other
        .iter()
        .take(MAX_OTHER_SHOWN)
        .map(|(k, v)| format!("{k} {v}"))
        .collect();
    if r.other.len() > MAX_OTHER_SHOWN {
        other.push(format!(
            "and {} more kinds",
            r.other.len() - MAX_OTHER_SHOWN
        ));
    }
    outln!(
        "records: {} scans, {} odometry, {} people, {} PARAM; other messages skipped: {}",
        r.scans,
        r.odometry,
        r.people,
        r.params,
        if other.is_empty() {
            "none".to_owned()
        } else {
            other.join(", ")
        }
    );
    outln!(
        "lines skipped: {} malformed, {} wrong range count, {} non-finite, {} scans with time going backwards",
        r.malformed,
        r.wrong_range_count,
        r.non_finite,
        r.time_backwards
    );
    if r.substituted_stamps > 0 {
        outln!(
            "time stamps: {} scans stamped 0 were given the log order with a nominal period of {} s",
            r.substituted_stamps,
            a.nominal_period
        );
    }
    if r.substituted_odometry_stamps > 0 {
        outln!(
            "time stamps: {} odometry records stamped 0 were given the last scan's stamp",
            r.substituted_odometry_stamps
        );
    }
    crate::console::bag_sources(r);
    crate::console::warn_unmounted(r);
    if let Some(f) = r.frame_rate {
        outln!(
            "frame rate: {} Hz ({}): time = frame / {} Hz; --frame-rate overrides",
            f.hz,
            f.rule,
            f.hz
        );
    }
    if r.people_time_backwards > 0 {
        outln!(
            "time: went back {} times between pedestrian rows (a file sorted by track; rows kept and grouped by frame)",
            r.people_time_backwards
        );
    }
    if r.scans > 0 {
        outln!(
            "scans used: {} (without a pose: {}, invalid geometry: {}){}",
            t.scans_used,
            t.scans_without_pose,
            t.scans_bad_geometry,
            match t.range_max_m {
                Some((lo, hi)) if lo == hi =>
                    format!("; maximum range {} m", super::query::coord(hi)),
                Some((lo, hi)) => format!(
                    "; maximum range {} to {} m",
                    super::query::coord(lo),
                    super::query::coord(hi)
                ),
                None => String::new(),
            }
        );
        let d = &t.dropped;
        outln!(
            "returns: {} valid; dropped {} (no return: {} at or above max range, {} +inf; invalid: {} NaN, {} zero, {} below min or -inf)",
            t.valid_returns,
            d.total(),
            d.at_or_above_max,
            d.infinite,
            d.nan,
            d.zero,
            d.below_min
        );
        if with_grove {
            outln!(
                "classified: {} hits on trees (structure), {} out of structure",
                t.tree_hits,
                t.valid_returns - t.tree_hits
            );
        } else {
            outln!("no grove given: every valid return is out of structure");
        }
    }
    let s = map.store();
    outln!(
        "offered: {} points in {} periods ({} rejected by the store as invalid)",
        t.offered,
        t.periods,
        t.rejected_by_store
    );
    outln!(
        "kept: {} (quota {}), {}; memory {} ({:.1} bytes per stored point)",
        s.len(),
        s.quota().map_or("none".to_owned(), |c| c.to_string()),
        super::p_text(s),
        human_bytes(s.memory_bytes()),
        s.memory_bytes() as f64 / s.len().max(1) as f64
    );
    if let Some(first) = &t.first_without_looks {
        eprintln!(
            "warning: {} scans recorded no looks (their hits are mapped), the first: {first}",
            t.scans_without_looks
        );
    }
    match map.looks() {
        Some(_) if log.format() == LogFormat::Pedestrians => {
            outln!("looks: none from a pedestrian file (people's positions, no laser beams)");
        }
        Some(l) => {
            let ls = l.store();
            outln!(
                "looks (observation effort): {} offered this run ({} per m of free beam{}), kept {} (quota {}), {}; memory {}",
                t.looks_offered,
                l.config().looks_per_m(),
                if t.looks_rejected > 0 {
                    format!(
                        "; {} more rejected by the store as beyond its frame",
                        t.looks_rejected
                    )
                } else {
                    String::new()
                },
                ls.len(),
                ls.quota().map_or("none".to_owned(), |c| c.to_string()),
                super::p_text(ls),
                human_bytes(l.memory_bytes())
            );
        }
        None => outln!("looks: not recorded (only the hits layer)"),
    }
}
