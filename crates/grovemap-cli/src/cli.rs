//! Command-line arguments.

use std::path::PathBuf;

use clap::{ArgGroup, Args, Parser, Subcommand};

/// Bounded-memory probabilistic maps of out-of-structure objects (weeds, workers, machines) in
/// orchards: a kernel density estimate over a recursively subsampled point store.
#[derive(Debug, Parser)]
#[command(name = "grovemap", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Stream a synthetic orchard's out-of-structure hits (weed patches and a worker's path)
    /// through a bounded store; write the map (map.grovemap), the stored points (CSV) and a
    /// density heat map (PNG).
    ///
    /// Example: grovemap demo --out out/demo
    Demo(DemoArgs),
    /// Print what a map file holds: counts, p, quota, alpha, extent, memory, bandwidth.
    ///
    /// Example: grovemap info out/demo/map.grovemap
    Info(InfoArgs),
    /// Draw a map file as a heat-map figure (PNG): axes in metres, colour bar, scale bar,
    /// optional contours, tree positions and a trajectory.
    ///
    /// Example: grovemap render out/demo/map.grovemap --out heat.png --overlay contours
    Render(RenderArgs),
    /// Export a map file's density grid: a Nav2 speed-filter mask (PGM + YAML), CSV, NumPy .npy.
    ///
    /// Example: grovemap export out/demo/map.grovemap --nav2-mask out/mask --npy grid.npy
    Export(ExportArgs),
    /// Print densities at query points and object probabilities in rectangles, from a map file
    /// or from a map built from a CSV of points (x,y, then optionally t and tag).
    ///
    /// Example: grovemap query --map out/demo/map.grovemap --at 12,3 --rect 10,2,14,4
    Query(QueryArgs),
    /// Build a map from a real robot log: CARMEN (.log), a scans CSV, or pedestrian
    /// trajectories (ETH/UCY obsmat.txt, Edinburgh CSV). Each scan is projected from its pose,
    /// optionally classified against a grove, and its out-of-structure hits are offered to the
    /// bounded store as one sampling period; the map file is written atomically at the end.
    ///
    /// Example: grovemap map --input intel-corrected.log --out intel.grovemap
    Map(MapArgs),
    /// Stream many observations through a bounded store and sample resident memory, to show it
    /// stays flat once the quota is reached.
    ///
    /// Example: grovemap soak --observations 100000000 --quota 100000
    Soak(SoakArgs),
    /// Run landmark EKF-SLAM on a recorded dataset against dead reckoning alone; report RMS
    /// position errors against GPS; write trajectories, landmarks, report.json and a picture.
    ///
    /// Example: grovemap slam --dataset victoria-park --data data/victoria-park --out out/slam
    Slam(SlamArgs),
    /// Reproduce the paper's simulations (Section 6): run a simulated grove through
    /// classification, EKF-SLAM and the bounded store; write report.json, the map files,
    /// Fig. 6 / Fig. 8-style figures and the per-stage run times (Fig. 12).
    ///
    /// Example: grovemap simulate weeds --out out/weeds
    Simulate(SimulateArgs),
}

/// `grovemap simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Which simulation.
    #[command(subcommand)]
    pub which: SimulateWhich,
}

/// The simulations of the paper's Section 6.
#[derive(Debug, Subcommand)]
pub enum SimulateWhich {
    /// Section 6.1: weeds around the trees, delta = 0.5 m, an unbounded store and one bounded
    /// at C = 1000 fed by the same run; compared with each other, with the true weed density
    /// and with a 1000-cell histogram.
    ///
    /// Example: grovemap simulate weeds --out out/weeds
    Weeds(SimulateRunArgs),
    /// Section 6.2: eight pruning workers and a casual one, delta = 0.3 m, C = 10,000; maps
    /// after the first and the last lap, the casual path's density against the regular paths'.
    ///
    /// Example: grovemap simulate workers --out out/workers --laps 10
    Workers(SimulateRunArgs),
}

/// Settings shared by the simulations.
#[derive(Debug, Args, Clone)]
pub struct SimulateRunArgs {
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Master seed of the simulated world (grove noise, weeds, workers, odometry, laser).
    #[arg(long, default_value_t = 2018)]
    pub seed: u64,
    /// Laps of the eight-shaped path [default: 1 for weeds, 10 for workers].
    #[arg(long)]
    pub laps: Option<u32>,
    /// Storage quota C [default: 1000 for weeds, 10000 for workers].
    #[arg(long)]
    pub quota: Option<usize>,
    /// Rows of the grove (the paper's 9 by default; fewer for a quick run).
    #[arg(long, default_value_t = 9)]
    pub rows: u32,
    /// Trees per row (the paper's 14 by default).
    #[arg(long, default_value_t = 14)]
    pub trees_per_row: u32,
    /// Cells per side of the common map grid (a power of two, 16..=4096).
    #[arg(long, default_value_t = 256)]
    pub grid: usize,
}

/// Settings of the bounded store shared by the subcommands.
#[derive(Debug, Args, Clone)]
pub struct StoreArgs {
    /// Storage quota C (observations kept); "inf" keeps everything.
    #[arg(long, default_value = "10000")]
    pub quota: String,
    /// Forgetting exponent alpha > 0 of the update p <- p (C/N)^alpha (1 = every observation
    /// equally likely to be kept; < 1 favours recent observations).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub alpha: f64,
    /// Seed of the store's random generator.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// `grovemap demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Observations offered in all.
    #[arg(long, default_value_t = 3_000_000)]
    pub observations: u64,
    /// Out-of-structure hits per sampling period (one laser scan's worth).
    #[arg(long, default_value_t = 100)]
    pub per_period: usize,
    /// Store settings.
    #[command(flatten)]
    pub store: StoreArgs,
    /// Kernel bandwidth: "scott", "silverman" or "HX,HY" in metres.
    #[arg(long, default_value = "0.3,0.3")]
    pub bandwidth: String,
    /// Heat map resolution, metres per pixel.
    #[arg(long, default_value_t = 0.1)]
    pub resolution: f64,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
}

/// `grovemap map`.
#[derive(Debug, Args)]
pub struct MapArgs {
    /// The log to read (a ROS 2 bag: its .mcap or .db3 file, its directory or its
    /// metadata.yaml).
    #[arg(long, value_name = "LOG")]
    pub input: PathBuf,
    /// Its format: "carmen", "csv" (scans and poses), "pedestrians", "mcap" or "db3" (ROS 2
    /// bags) [default: recognised from the first bytes and the file name].
    #[arg(long)]
    pub format: Option<String>,
    /// The scan topic of a ROS 2 bag [default: the first sensor_msgs/msg/LaserScan topic].
    #[arg(long)]
    pub topic: Option<String>,
    /// The grove: a TOML file (a regular plantation: rows, spacing, heading, missing trees,
    /// corrections; or a list of trees) or a CSV of tree positions (x,y per line, world frame).
    /// Laser hits within trunk radius + delta of a tree are structure and not stored; the map
    /// keeps the grove. Without it every valid hit is out-of-structure (right for a log without
    /// trees, such as an office).
    #[arg(long, value_name = "GROVE.TOML|TREES.CSV")]
    pub grove: Option<PathBuf>,
    /// Trunk radius of the trees of a --grove CSV, metres (a TOML grove gives its own).
    #[arg(long, default_value_t = 0.15)]
    pub trunk_radius: f64,
    /// Classification threshold delta beyond the bark, metres (paper, Section 4).
    #[arg(long, default_value_t = 0.3)]
    pub delta: f64,
    /// Store settings (not with --append: the map's own carry on).
    #[command(flatten)]
    pub store: StoreArgs,
    /// Kernel bandwidth stored with the map: "scott", "silverman" or "HX,HY" in metres
    /// [default: 0.2,0.2; with --append the map's own].
    #[arg(long)]
    pub bandwidth: Option<String>,
    /// Maximum range of scans whose log gives none (CARMEN FLASER), metres: readings at or
    /// above it are no return [default: the log's robot_front_laser_max, else 49.9].
    #[arg(long)]
    pub range_max: Option<f64>,
    /// Time between scans assumed when a log's time stamps are all zero, seconds.
    #[arg(long, default_value_t = 1.0)]
    pub nominal_period: f64,
    /// Frame rate of a pedestrian file, Hz [default: 15 for eth_univ, 25 for other ETH/UCY
    /// folders, 9 for the Edinburgh Forum].
    #[arg(long)]
    pub frame_rate: Option<f64>,
    /// Stop at the first malformed line instead of counting and skipping it.
    #[arg(long)]
    pub strict: bool,
    /// The map's default reconstruction grid, "X0,Y0,X1,Y1" in metres (world frame), kept in
    /// the map file so `render` and `export` cover these cells [default: none, or with
    /// --append the map's own].
    #[arg(long, value_name = "X0,Y0,X1,Y1", allow_hyphen_values = true)]
    pub grid: Option<String>,
    /// Cell size of --grid, metres.
    #[arg(long, default_value_t = 0.1, requires = "grid")]
    pub grid_resolution: f64,
    /// The map file to write.
    #[arg(long, value_name = "MAP")]
    pub out: PathBuf,
    /// Continue the map already in --out: its store (p, quota, alpha, generator) carries on.
    #[arg(long, conflicts_with_all = ["quota", "alpha", "seed"])]
    pub append: bool,
}

/// `grovemap info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The map file (written by `grovemap demo`, say).
    #[arg(value_name = "MAP")]
    pub map: PathBuf,
}

/// `grovemap query`.
#[derive(Debug, Args)]
#[command(group(ArgGroup::new("input").required(true).args(["points", "map"])))]
pub struct QueryArgs {
    /// CSV of observations: x,y and optionally t and tag per line (metres, seconds); a header line is allowed.
    #[arg(long)]
    pub points: Option<PathBuf>,
    /// A map file to query instead of building a map from --points (the store settings and
    /// --period then do not apply).
    #[arg(long, value_name = "MAP", conflicts_with_all = ["quota", "alpha", "seed", "period"])]
    pub map: Option<PathBuf>,
    /// Store settings (the points are offered one line per period unless --period is set).
    #[command(flatten)]
    pub store: StoreArgs,
    /// Observations per sampling period when feeding the store.
    #[arg(long, default_value_t = 1)]
    pub period: usize,
    /// Kernel bandwidth: "scott", "silverman" or "HX,HY" in metres [default: scott with
    /// --points, the map's own with --map].
    #[arg(long)]
    pub bandwidth: Option<String>,
    /// Truncation accuracy relative to the kernel's peak value [default: 1e-9 with --points,
    /// the map's own with --map].
    #[arg(long)]
    pub accuracy: Option<f64>,
    /// A query point "X,Y" (repeatable).
    #[arg(long = "at", value_name = "X,Y", allow_hyphen_values = true)]
    pub at: Vec<String>,
    /// A CSV of query points (x,y per line).
    #[arg(long)]
    pub queries: Option<PathBuf>,
    /// A rectangle "X0,Y0,X1,Y1" whose object probability to print (repeatable).
    #[arg(long = "rect", value_name = "X0,Y0,X1,Y1", allow_hyphen_values = true)]
    pub rect: Vec<String>,
}

/// `grovemap soak`.
#[derive(Debug, Args)]
pub struct SoakArgs {
    /// Observations to stream.
    #[arg(long, default_value_t = 100_000_000)]
    pub observations: u64,
    /// Storage quota C.
    #[arg(long, default_value_t = 100_000)]
    pub quota: usize,
    /// One density query per this many observations.
    #[arg(long, default_value_t = 1000)]
    pub query_every: u64,
    /// Observations per period.
    #[arg(long, default_value_t = 1000)]
    pub per_period: usize,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// How to lay out and fill the density grid of `render` and `export`.
#[derive(Debug, Args, Clone)]
pub struct GridArgs {
    /// Cell size of the grid, metres [default: the map's own grid when it has one and no
    /// --extent is given, else 0.1].
    #[arg(long)]
    pub resolution: Option<f64>,
    /// The area to cover "X0,Y0,X1,Y1" in metres (default: the map's own grid when it has one,
    /// else the stored points plus a margin of five bandwidths).
    #[arg(long, value_name = "X0,Y0,X1,Y1", allow_hyphen_values = true)]
    pub extent: Option<String>,
    /// Kernel bandwidth: "map" (the map file's own), "botev" (Botev's diffusion selector,
    /// kde2d), "scott", "silverman" or "HX,HY" in metres.
    #[arg(long, default_value = "map")]
    pub bandwidth: String,
}

/// `grovemap render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// The map file.
    #[arg(value_name = "MAP")]
    pub map: PathBuf,
    /// The PNG to write.
    #[arg(long)]
    pub out: PathBuf,
    /// The grid.
    #[command(flatten)]
    pub grid: GridArgs,
    /// Overlays, comma-separated: "contours" (at 25, 50, 75 % of the maximum). Trees and a
    /// trajectory come from --trees and --trajectory.
    #[arg(long, value_delimiter = ',')]
    pub overlay: Vec<String>,
    /// A CSV of tree positions (x,y per line) to draw [default: the map's grove, if any].
    #[arg(long)]
    pub trees: Option<PathBuf>,
    /// A CSV of a trajectory (x,y per line, in order) to draw.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// Colour map: "viridis" or "white-red" (like the paper's figures).
    #[arg(long, default_value = "white-red")]
    pub colormap: String,
    /// Title above the map.
    #[arg(long, default_value = "")]
    pub title: String,
    /// Zoom window "X0,Y0,X1,Y1" in metres.
    #[arg(long, value_name = "X0,Y0,X1,Y1", allow_hyphen_values = true)]
    pub zoom: Option<String>,
    /// Image width in pixels.
    #[arg(long, default_value_t = 1200)]
    pub width: u32,
}

/// `grovemap export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The map file.
    #[arg(value_name = "MAP")]
    pub map: PathBuf,
    /// The grid.
    #[command(flatten)]
    pub grid: GridArgs,
    /// Write a Nav2 speed mask (NAME.pgm + NAME.yaml) into this directory.
    #[arg(long, value_name = "DIR")]
    pub nav2_mask: Option<PathBuf>,
    /// Base name of the mask files.
    #[arg(long, default_value = "speed_mask")]
    pub mask_name: String,
    /// Speed reduction gain k of 100 / (1 + k sqrt(p)).
    #[arg(long, default_value_t = 2.0)]
    pub k: f64,
    /// Below this collision probability a cell has no speed limit (mask value 0).
    #[arg(long, default_value_t = 0.01)]
    pub p_min: f64,
    /// Side of the robot-sized square whose object probability sets each cell's limit, metres.
    #[arg(long, default_value_t = 0.6)]
    pub robot_side: f64,
    /// Write the density grid as CSV (x_m,y_m,density per cell centre).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write the density grid as a NumPy .npy file (shape (height, width), row 0 at the bottom).
    #[arg(long)]
    pub npy: Option<PathBuf>,
}

/// Datasets `grovemap slam` can read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Dataset {
    /// ACFR's Victoria Park (Sydney): dead reckoning, GPS and per-scan tree detections.
    VictoriaPark,
}

/// `grovemap slam`.
#[derive(Debug, Args)]
pub struct SlamArgs {
    /// Which dataset layout --data holds.
    #[arg(long, value_enum, default_value = "victoria-park")]
    pub dataset: Dataset,
    /// The dataset directory.
    #[arg(long)]
    pub data: PathBuf,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out/slam")]
    pub out: PathBuf,
    /// Stop after this many seconds of the log (default: all of it).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Range standard deviation of a detection, metres.
    #[arg(long, default_value_t = 0.5)]
    pub range_sd: f64,
    /// Bearing standard deviation of a detection, degrees.
    #[arg(long, default_value_t = 1.5)]
    pub bearing_sd_deg: f64,
    /// Encoder speed error, relative.
    #[arg(long, default_value_t = 0.05)]
    pub speed_sd_rel: f64,
    /// Encoder speed error, absolute, m/s per 25 ms sample.
    #[arg(long, default_value_t = 0.3)]
    pub speed_sd: f64,
    /// Steering angle error, degrees per 25 ms sample.
    #[arg(long, default_value_t = 3.0)]
    pub steering_sd_deg: f64,
    /// Detections farther than this are not used, metres.
    #[arg(long, default_value_t = 40.0)]
    pub max_range: f64,
    /// Association gate: chi-square quantile probability (2 degrees of freedom).
    #[arg(long, default_value_t = 0.99)]
    pub gate: f64,
    /// Squared Mahalanobis distance beyond which an unmatched detection may start a landmark.
    #[arg(long, default_value_t = 25.0)]
    pub new_landmark_chi2: f64,
    /// Sightings before a tentative landmark enters the state.
    #[arg(long, default_value_t = 3)]
    pub confirm_hits: u32,
    /// The laser's position ahead of the rear-axle centre, metres (default L + a = 3.78).
    #[arg(long, allow_negative_numbers = true)]
    pub laser_x: Option<f64>,
    /// The laser's position left of the centre line, metres (default b = 0.50).
    #[arg(long, allow_negative_numbers = true)]
    pub laser_y: Option<f64>,
    /// Largest GPS speed between consecutive fixes accepted as valid, m/s.
    #[arg(long, default_value_t = 8.0)]
    pub gps_max_speed: f64,
    /// Picture scale, pixels per metre (0 = no picture).
    #[arg(long, default_value_t = 3.0)]
    pub px_per_m: f64,
}
