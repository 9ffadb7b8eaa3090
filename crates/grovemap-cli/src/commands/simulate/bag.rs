//! `--bag`: a simulated run recorded as a ROS 2 bag (MCAP) for ROS tools and for `grovemap
//! map`, with the grove SLAM starts from (`RUN.grove.toml`) and the true sensor poses
//! (`RUN.truth.csv`, for `grovemap slam --truth`) beside it.
//!
//! Per scan, all stamped with the scan's time: the wheel odometry on `/odom` (`odom ->
//! base_link`, its twist the odometry's own increment over the scan period) and the same
//! transform on `/tf`, the true pose
//! on `/ground_truth/pose` (`map`), and the scan on `/scan` (frame `laser`, ROS angles:
//! the paper's bearing minus pi/2, so the first beam is on the right; no return is +inf, as
//! REP 117 asks). `/tf_static` carries the mount `base_link -> laser` once.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result};
use grovemap::Grove;
use grovemap_io::rosbag::{BagTopics, BagWriter, LaserScanMsg};
use grovemap_io::{AtomicFile, format_grove_toml, write_atomic};
use grovemap_sim::{Laser, SimFrame, Simulation};

use crate::console::outln;

/// The topic of the trial's person's true position.
pub(crate) const PERSON_TOPIC: &str = "/person/ground_truth";

/// The grove file written beside a bag: `run.mcap` gives `run.grove.toml`.
pub(crate) fn grove_path(bag: &Path) -> PathBuf {
    let mut name = bag
        .file_stem()
        .map_or_else(|| "run".into(), std::ffi::OsStr::to_os_string);
    name.push(".grove.toml");
    bag.with_file_name(name)
}

/// The true sensor poses written beside a bag: `run.mcap` gives `run.truth.csv` (the format
/// of `simulate slam --log`'s, which `grovemap slam --truth` reads).
pub(crate) fn truth_path(bag: &Path) -> PathBuf {
    super::slam::truth_path(bag)
}

/// A run being recorded into a bag (written atomically: the file appears at
/// [`BagRecorder::finish`]; an error or a stop before leaves what was there).
pub(crate) struct BagRecorder {
    path: PathBuf,
    writer: BagWriter<AtomicFile>,
    laser: Laser,
    angle_min_rad: f32,
    angle_increment_rad: f32,
    grove: Grove,
    delta_m: f64,
    /// `RUN.truth.csv`, streamed like the bag and committed with it.
    truth: AtomicFile,
    scans: u64,
    /// Whether the person's position was recorded.
    person: bool,
}

impl BagRecorder {
    /// Starts the bag of `sim`'s run at `path` (checked: its directory exists, it is not a
    /// directory, and neither it nor the files beside it is one of `inputs`); `delta_m` is the
    /// run's classification threshold, for the command printed at the end.
    pub(crate) fn create(
        path: &Path,
        sim: &Simulation,
        delta_m: f64,
        inputs: &[&Path],
    ) -> Result<Self> {
        let grove = Grove::Regular(sim.world().grove().nominal().clone());
        Self::create_with(path, sim.laser().clone(), grove, delta_m, inputs)
    }

    /// [`BagRecorder::create`] for a run of `laser` in `grove` that is not a [`Simulation`]
    /// (the coverage scenario's corridors).
    pub(crate) fn create_with(
        path: &Path,
        laser: Laser,
        grove: Grove,
        delta_m: f64,
        inputs: &[&Path],
    ) -> Result<Self> {
        super::check_output_file("--bag", path)?;
        // An MCAP file's name: also keeps the bag off the run's own outputs (report.json,
        // maps, figures, CSV), which a bag of the same name would silently replace.
        anyhow::ensure!(
            path.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("mcap")),
            "--bag {}: the bag's name must end in .mcap (an MCAP file)",
            path.display()
        );
        for p in [path.to_path_buf(), grove_path(path), truth_path(path)] {
            grovemap_io::ensure_not_an_input(&p, inputs)?;
        }
        let g = laser.geometry();
        let a0 = g.beam_angle_robot_rad(0).unwrap_or(0.0);
        let a1 = g.beam_angle_robot_rad(1).unwrap_or(a0);
        let file = AtomicFile::create(path)?;
        let mut truth = AtomicFile::create(&truth_path(path))?;
        truth.write_all(b"t,x,y,theta\n")?;
        let c = laser.config();
        let mount = grovemap::Pose2::new(c.mount_x_m, c.mount_y_m, 0.0);
        let writer = BagWriter::new(file, BagTopics::default(), mount)
            .with_context(|| format!("--bag {}", path.display()))?;
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            angle_min_rad: a0 as f32,
            angle_increment_rad: (a1 - a0) as f32,
            laser,
            grove,
            delta_m,
            truth,
            scans: 0,
            person: false,
        })
    }

    /// Records one scan with its odometry and true pose.
    pub(crate) fn record(&mut self, f: &SimFrame) -> Result<()> {
        let dt = self.laser.period_s();
        let inc = f.odom_increment;
        let v = inc.x_m.hypot(inc.y_m).copysign(inc.x_m) / dt;
        let w = inc.theta_rad / dt;
        let c = self.laser.config();
        let max = c.range_max_m as f32;
        let n = f.ranges_m.len();
        let scan = LaserScanMsg {
            stamp_s: f.t_s,
            frame_id: self.writer.topics().laser_frame.clone(),
            angle_min_rad: self.angle_min_rad,
            angle_max_rad: self.angle_min_rad
                + self.angle_increment_rad * n.saturating_sub(1) as f32,
            angle_increment_rad: self.angle_increment_rad,
            range_min_m: c.range_min_m as f32,
            range_max_m: max,
            ranges_m: f
                .ranges_m
                .iter()
                .map(|&r| if r >= max { f32::INFINITY } else { r })
                .collect(),
        };
        let context = || format!("--bag {}", self.path.display());
        // The odometry's own uncertainty, as a base's odometry node publishes it: the pose's
        // propagated covariance, and the twist's from the increment's variances over the
        // scan period (v = ds / dt, w = dtheta / dt; the two noises are independent).
        let c = f.odom_covariance;
        let [var_ds, var_dth] = f.odom_increment_variance;
        let cov = grovemap_io::rosbag::PlanarCovariance {
            pose: std::array::from_fn(|i| std::array::from_fn(|j| c[(i, j)])),
            twist: [[var_ds / (dt * dt), 0.0], [0.0, var_dth / (dt * dt)]],
        };
        self.writer
            .write_odometry_with_covariance(f.t_s, f.odom_pose, v, w, &cov)
            .with_context(context)?;
        // The same pose on /tf, as a robot's odometry node broadcasts it: RViz, Nav2 and
        // `ros2 bag play` users get the odom -> base_link -> laser tree without a relay.
        self.writer
            .write_transform(
                f.t_s,
                grovemap_io::rosbag::ODOM_FRAME,
                grovemap_io::rosbag::BASE_FRAME,
                f.odom_pose,
            )
            .with_context(context)?;
        self.writer
            .write_ground_truth(f.t_s, f.true_pose)
            .with_context(context)?;
        self.writer
            .write_scan(&scan, dt as f32)
            .with_context(context)?;
        let p = self.laser.sensor_pose(f.true_pose);
        writeln!(self.truth, "{},{},{},{}", f.t_s, p.x_m, p.y_m, p.theta_rad)?;
        self.scans += 1;
        Ok(())
    }

    /// Replaces the grove written beside the bag (a run whose trees are known only once it has
    /// run).
    pub(crate) fn set_grove(&mut self, grove: Grove) {
        self.grove = grove;
    }

    /// Records the true position of the trial's person at `t_s` on `/person/ground_truth`
    /// (`PoseStamped`, frame `map`, heading 0).
    pub(crate) fn record_person(&mut self, t_s: f64, p: grovemap::Point2) -> Result<()> {
        let pose = grovemap::Pose2::new(p.x, p.y, 0.0);
        self.person = true;
        self.writer
            .write_pose(PERSON_TOPIC, t_s, grovemap_io::rosbag::MAP_FRAME, pose)
            .with_context(|| format!("--bag {}", self.path.display()))
    }

    /// Finishes the bag, writes its grove file and says so.
    pub(crate) fn finish(self) -> Result<()> {
        let context = || format!("--bag {}", self.path.display());
        let file = self.writer.finish().with_context(context)?;
        file.commit()?;
        let grove = grove_path(&self.path);
        let text = format_grove_toml(&self.grove);
        write_atomic(&grove, |w| w.write_all(text.as_bytes()))?;
        let truth = truth_path(&self.path);
        self.truth.commit()?;
        outln!(
            "wrote {} (ROS 2 bag: {} scans on /scan, /odom, /tf, /tf_static, /ground_truth/pose{}), {} (the grove SLAM starts from) and {} (the true sensor poses); map it again with: grovemap map --input {} --grove {} --delta {} --out {}, or score SLAM on it with: grovemap slam --input {} --grove {} --delta {} --truth {} --out {}",
            self.path.display(),
            self.scans,
            if self.person {
                format!(", {PERSON_TOPIC}")
            } else {
                String::new()
            },
            grove.display(),
            truth.display(),
            self.path.display(),
            grove.display(),
            self.delta_m,
            self.path.with_extension("grovemap").display(),
            self.path.display(),
            grove.display(),
            self.delta_m,
            truth.display(),
            self.path.with_file_name("slam").display()
        );
        Ok(())
    }
}
