//! Command-line arguments.

use std::path::PathBuf;

use clap::{ArgGroup, Args, CommandFactory as _, FromArgMatches as _, Parser, Subcommand};

/// Bounded-memory probabilistic maps of out-of-structure objects (weeds, workers, machines) in
/// orchards: a kernel density estimate over a recursively subsampled point store.
#[derive(Debug, Parser)]
#[command(name = "grovemap", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

impl Cli {
    /// Parses the process's arguments, exiting with clap's message on a usage error.
    ///
    /// Every flag that takes a value accepts one that starts with a minus sign and a digit, so
    /// `--quota -5` reaches the flag's own check ("at least 1") instead of clap's "unexpected
    /// argument '-5'".
    pub fn parse_args() -> Self {
        let matches = Self::command_line().get_matches();
        Self::from_arg_matches(&matches).unwrap_or_else(|e| e.exit())
    }

    /// The command definition [`Cli::parse_args`] uses.
    pub fn command_line() -> clap::Command {
        fn negatives(cmd: clap::Command) -> clap::Command {
            cmd.mut_args(|a| {
                if a.get_action().takes_values() {
                    a.allow_negative_numbers(true)
                } else {
                    a
                }
            })
            .mut_subcommands(negatives)
        }
        negatives(Self::command())
    }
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
    /// Print what a map file holds: counts, p, quota, policy (alpha or half-life), extent,
    /// memory, bandwidth.
    ///
    /// Example: grovemap info out/demo/map.grovemap
    Info(InfoArgs),
    /// Draw a map file as a heat-map figure (PNG): axes in metres, colour bar, scale bar,
    /// optional contours, tree positions and a trajectory.
    ///
    /// Example: grovemap render out/demo/map.grovemap --out heat.png --overlay contours
    Render(RenderArgs),
    /// Export a map file's density grid: a Nav2 speed-filter mask (PGM + YAML), CSV, NumPy
    /// .npy; or its stored observations as CSV.
    ///
    /// Example: grovemap export out/demo/map.grovemap --nav2-mask out/mask --npy grid.npy
    Export(ExportArgs),
    /// Print densities at query points and object probabilities in rectangles, from a map file
    /// or from a map built from a CSV of points (x,y, then optionally t and tag).
    ///
    /// Example: grovemap query out/demo/map.grovemap --at 12,3 --rect 10,2,14,4
    Query(QueryArgs),
    /// Build a map from a real robot log: a ROS 2 bag (MCAP or SQLite: LaserScan with Odometry
    /// or TF poses), CARMEN (.log), a scans CSV, or pedestrian trajectories (ETH/UCY
    /// obsmat.txt, Edinburgh CSV). Each scan is projected from its pose,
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
    /// Or, with --input, on any robot log the map command reads, from the prior map of --grove
    /// or, without it, mapping the trunks found on the raw scans: the corrected trajectory, the
    /// estimated trees, a picture and a summary.
    ///
    /// Example: grovemap slam --dataset victoria-park --data data/victoria-park --out out/slam
    ///
    /// Example: grovemap slam --input run.csv --grove trees.csv --out out/run
    ///
    /// Example: grovemap slam --input run.csv --trunk-radius 0.1 --out out/run
    Slam(SlamArgs),
    /// Reproduce the paper's simulations (Section 6) and its trial (Section 7): run a simulated
    /// grove through classification, EKF-SLAM and the bounded store (and, for the trial, the
    /// cautious controller in closed loop); write report.json, the map files, the figures.
    ///
    /// Example: grovemap simulate weeds --out out/weeds
    Simulate(SimulateArgs),
    /// Grovemap's side of the benchmarks against peer libraries (`tools/bench/run.py`): reads
    /// the harness's .npy files, times itself over several runs and prints one JSON object.
    #[command(subcommand, hide = true)]
    BenchPeer(BenchPeerArgs),
}

/// The workloads of `grovemap bench-peer`.
#[derive(Debug, Subcommand)]
pub enum BenchPeerArgs {
    /// Point densities: an unbounded store of every stored point, densities at every query.
    Points(BenchPointsArgs),
    /// Botev's kde2d with bandwidth selection over Botev's default limits.
    Kde2d(BenchKde2dArgs),
    /// The fixed-bandwidth grid estimate on a square grid.
    Grid(BenchGridArgs),
    /// A (bounded) store fed scans of (x, y, t) rows: memory, insertion, queries, kde2d map.
    Store(BenchStoreArgs),
}

/// `grovemap bench-peer points`.
#[derive(Debug, Args)]
pub struct BenchPointsArgs {
    /// Stored points: .npy of shape (n, 2), float64, metres.
    #[arg(long)]
    pub stored: PathBuf,
    /// Query points: .npy of shape (m, 2).
    #[arg(long)]
    pub queries: PathBuf,
    /// Kernel bandwidth "HX,HY", metres.
    #[arg(long, default_value = "0.3,0.3", allow_hyphen_values = true)]
    pub bandwidth: String,
    /// Truncation accuracy relative to the kernel's peak value.
    #[arg(long, default_value_t = 1e-9)]
    pub accuracy: f64,
    /// Timed runs (the JSON gives each and the median).
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
    /// Time only the one-core batch (snapshot build included), not the parallel one.
    #[arg(long)]
    pub one_core_only: bool,
    /// Write the densities (one-core run) here as .npy of shape (m,).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `grovemap bench-peer kde2d`.
#[derive(Debug, Args)]
pub struct BenchKde2dArgs {
    /// Points: .npy of shape (n, 2).
    #[arg(long)]
    pub points: PathBuf,
    /// Cells per side (a power of two).
    #[arg(long, default_value_t = 512)]
    pub n: usize,
    /// Timed runs.
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
    /// Write the density (n, n), row iy, here as .npy.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `grovemap bench-peer grid`.
#[derive(Debug, Args)]
pub struct BenchGridArgs {
    /// Points: .npy of shape (n, 2).
    #[arg(long)]
    pub points: PathBuf,
    /// Kernel bandwidth "HX,HY", metres.
    #[arg(long, allow_hyphen_values = true)]
    pub bandwidth: String,
    /// Outer corner "X,Y" of cell (0, 0), metres.
    #[arg(long, allow_hyphen_values = true)]
    pub origin: String,
    /// Cell side, metres.
    #[arg(long)]
    pub resolution: f64,
    /// Cells per side.
    #[arg(long)]
    pub cells: usize,
    /// Oversampling factor of the binning grid.
    #[arg(long, default_value_t = 1)]
    pub oversample: usize,
    /// Timed runs.
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
    /// Write the density (cells, cells), row j, here as .npy.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `grovemap bench-peer store`.
#[derive(Debug, Args)]
pub struct BenchStoreArgs {
    /// Observations: .npy of shape (n, 3) with columns x, y (metres), t (seconds); rows of
    /// equal t form one sampling period.
    #[arg(long)]
    pub points: PathBuf,
    /// Storage quota C, or "inf".
    #[arg(long, default_value = "1000")]
    pub quota: String,
    /// Seed of the store's generator.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Query points: .npy of shape (m, 2), timed with the kde2d-selected bandwidth.
    #[arg(long)]
    pub queries: Option<PathBuf>,
    /// Outer corner "X,Y" of the square map grid, metres.
    #[arg(long, allow_hyphen_values = true)]
    pub grid_origin: String,
    /// Cell side of the map grid, metres.
    #[arg(long)]
    pub grid_resolution: f64,
    /// Cells per side of the map grid (a power of two).
    #[arg(long, default_value_t = 256)]
    pub grid_cells: usize,
    /// Compute kde2d on a grid fine enough for its bandwidth (cells at most half of it), at
    /// most this many cells per side (a power of two), and average it onto the map grid's
    /// cells (`kde2d_cell_means`); without it, kde2d runs on the map grid itself.
    #[arg(long)]
    pub max_n: Option<usize>,
    /// Timed runs.
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
    /// Write the kde2d map (cells, cells), row iy, here as .npy.
    #[arg(long)]
    pub out: Option<PathBuf>,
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
    /// Section 7: the closed-loop cautious-navigation trial. A scaled grove of cones, a stool
    /// in the first corridor, a person crossing the second; every scan runs classification,
    /// SLAM, the store update, the collision probability and the controller, whose commands
    /// drive the simulated robot. Reports collisions, clearances, speeds in the high-traffic
    /// zones against elsewhere; writes report.json, series.csv, the speeds and p over time
    /// (Fig. 11) and the map with the trajectory (Fig. 10).
    ///
    /// Example: grovemap simulate trial --out out/trial
    Trial(SimulateTrialArgs),
    /// SLAM against ground truth (Section 4's SLAM block on the simulated grove, weeds as
    /// out-of-structure objects): the absolute trajectory error of dead reckoning and of SLAM,
    /// the tree position error of the nominal map and of SLAM, and the share of hits
    /// classified as the wrong kind with and without SLAM; report.json, trajectories and
    /// trees as CSV, figures.
    ///
    /// Example: grovemap simulate slam --out out/sim-slam
    Slam(SimulateSlamArgs),
    /// Beyond the paper (issue 9): uneven coverage. One corridor driven ten times as often as
    /// another, the same true worker presence in both; the paper's hit density against the
    /// effort-normalised presence probability, per corridor, with both maps side by side.
    ///
    /// Example: grovemap simulate coverage --out out/coverage
    Coverage(CoverageArgs),
    /// Beyond the paper (issue 9): a worker's usual area changes halfway through the run;
    /// how fast each forgetting policy (alpha = 1, alpha < 1, half-lives) moves the map to the
    /// new area, against its stated half-life. Writes report.json, shift_share.png and one
    /// map file per policy.
    ///
    /// Example: grovemap simulate shift --out out/shift
    Shift(SimulateShiftArgs),
}

/// Settings of `grovemap simulate trial`.
#[derive(Debug, Args, Clone)]
pub struct SimulateTrialArgs {
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Master seed of the simulated world (cone noise, odometry, laser).
    #[arg(long, default_value_t = 2018)]
    pub seed: u64,
    /// Simulated seconds (the paper's trial ran 500 s; at most 86400, one day), rounded up
    /// to whole 0.1 s control periods.
    #[arg(long, default_value_t = 500.0, allow_negative_numbers = true, value_parser = crate::flags::simulated_s)]
    pub duration_s: f64,
    /// Replace the scripted walker by a recorded pedestrian (ETH/UCY obsmat.txt or the
    /// Edinburgh CSV): the person who walks farthest in the file, moved and scaled onto the
    /// crossing (time scaled alike, so the walking speed stays real), forward and back.
    #[arg(long)]
    pub pedestrians: Option<PathBuf>,
    /// Frame rate of the pedestrian file's frame numbers, Hz, at most 1000 (only with
    /// --pedestrians) [default: by dataset].
    #[arg(long, requires = "pedestrians", allow_negative_numbers = true, value_parser = crate::flags::frame_rate_hz)]
    pub frame_rate: Option<f64>,
    /// Also record the run as a ROS 2 bag (MCAP) for ROS tools and `grovemap map`: the laser
    /// scans on /scan (frame laser, ROS angles, no return +inf), the wheel odometry on /odom
    /// (odom -> base_link), the mount on /tf_static and the true pose on /ground_truth/pose
    /// (map); beside it RUN.grove.toml, the regular grove SLAM starts from, and RUN.truth.csv,
    /// the true sensor poses (for `grovemap slam --truth`). Its directory must exist.
    #[arg(long, value_name = "RUN.mcap")]
    pub bag: Option<PathBuf>,
}

/// `grovemap simulate slam`.
#[derive(Debug, Args, Clone)]
pub struct SimulateSlamArgs {
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Master seed of the simulated world (grove noise, weeds, odometry, laser).
    #[arg(long, default_value_t = 2018)]
    pub seed: u64,
    /// Laps of the eight-shaped path.
    #[arg(long, default_value_t = 1)]
    pub laps: u32,
    /// Rows of the grove.
    #[arg(long, default_value_t = 9)]
    pub rows: u32,
    /// Trees per row.
    #[arg(long, default_value_t = 14)]
    pub trees_per_row: u32,
    /// Classification threshold delta beyond the bark, metres (Section 6.1's 0.5).
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true, value_parser = crate::flags::positive)]
    pub delta: f64,
    /// What SLAM starts from: `grove`, the nominal regular grove (the paper's case), or
    /// `none`, no map: trunks found on the raw scans and mapped as new landmarks, scored by
    /// associating them with the true trees (mapped, false, duplicates, position error).
    #[arg(long, value_enum, default_value = "grove")]
    pub prior: SimPrior,
    /// Also write the run as a scans CSV log that `grovemap slam --input` reads (the sensor's
    /// dead-reckoning pose per scan), and beside it LOG.truth.csv (`--log run.csv` writes
    /// run.truth.csv) with the sensor's true pose (t,x,y,theta) per scan, to score a SLAM run
    /// on the log. Its directory must exist.
    #[arg(long, value_name = "LOG.csv")]
    pub log: Option<PathBuf>,
    /// Also record the run as a ROS 2 bag (MCAP) for ROS tools and `grovemap map`: the laser
    /// scans on /scan (frame laser, ROS angles, no return +inf), the wheel odometry on /odom
    /// (odom -> base_link), the mount on /tf_static and the true pose on /ground_truth/pose
    /// (map); beside it RUN.grove.toml, the regular grove SLAM starts from, and RUN.truth.csv,
    /// the true sensor poses (for `grovemap slam --truth`). Its directory must exist.
    #[arg(long, value_name = "RUN.mcap")]
    pub bag: Option<PathBuf>,
    /// Weed patches around the trees [default: the scenario's 150]. They are static circles
    /// of 0.1 to 0.3 m radius: without a prior map, the ones of trunk size are mapped as
    /// landmarks too.
    #[arg(long)]
    pub weed_patches: Option<u32>,
    /// With `--prior none`: `off`, `auto` (fit the orchard's regular grid, heading, spacings
    /// and origin, to the mapped trees, then take only trunks near a grid place for trees) or
    /// `ROW,TREE` (the same with these spacings in metres, e.g. `6,4`).
    #[arg(
        long,
        default_value = "off",
        value_name = "off|auto|ROW,TREE",
        allow_hyphen_values = true
    )]
    pub grid: String,
}

/// The prior map of `grovemap simulate slam`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SimPrior {
    /// The nominal regular grove.
    Grove,
    /// No prior map.
    None,
}

/// Settings of `grovemap simulate coverage` (the rest as `grovemap_sim::coverage`'s defaults).
#[derive(Debug, Args, Clone)]
pub struct CoverageArgs {
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Master seed (worker phases, laser noise, stores, look sampler).
    #[arg(long, default_value_t = 2018)]
    pub seed: u64,
    /// Passes along the busy corridor (at least 1).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..))]
    pub passes_busy: u32,
    /// Passes along the quiet corridor (at least 1).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pub passes_quiet: u32,
    /// Length of each corridor, metres.
    #[arg(long, default_value_t = 24.0, allow_negative_numbers = true, value_parser = crate::flags::positive)]
    pub corridor_length: f64,
    /// True presence of a worker at each place (fraction of the time, strictly between 0 and 1).
    #[arg(long, default_value_t = 0.3, allow_negative_numbers = true, value_parser = crate::flags::open_fraction)]
    pub presence: f64,
    /// Quota of the hits store (1 to 2^31 - 1).
    #[arg(long, default_value_t = 10_000, value_parser = crate::flags::quota)]
    pub quota: usize,
    /// Quota of the store of looks (1 to 2^31 - 1).
    #[arg(long, default_value_t = 200_000, value_parser = crate::flags::quota)]
    pub looks_quota: usize,
    /// Expected looks per metre of free beam.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true, value_parser = crate::flags::positive)]
    pub looks_per_m: f64,
    /// Cell size of the figures' grids, metres.
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true, value_parser = crate::flags::positive)]
    pub resolution: f64,
    /// Also record the run as a ROS 2 bag (MCAP): /scan, /odom and /tf (exact poses: the
    /// scenario has no odometry error; between passes the robot jumps to the next corridor's
    /// start), /tf_static, /ground_truth/pose; beside it RUN.grove.toml, the corridors' trees,
    /// and RUN.truth.csv. Its directory must exist.
    #[arg(long, value_name = "RUN.mcap")]
    pub bag: Option<PathBuf>,
}

/// Settings of `grovemap simulate shift`.
#[derive(Debug, Args, Clone)]
pub struct SimulateShiftArgs {
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Master seed of the simulated world.
    #[arg(long, default_value_t = 2018)]
    pub seed: u64,
    /// How long the worker works in the old area before changing, seconds (at most 43200).
    /// The worker walks a 4 m line back and forth at 1 m/s, so the time is snapped to whole
    /// walks: floor(SECONDS / 4) walks, made odd (at least one), and the worker leaves the old
    /// area 1.5 s after the last (1 to 7 give 5.5 s, 1800 gives 1805.5 s; the run prints the
    /// times used). It then walks 5 s to the new area and works there as long, so the run
    /// lasts twice the snapped time plus 6.5 s.
    #[arg(long, default_value_t = 1800.0, allow_negative_numbers = true, value_parser = crate::flags::half_run_s)]
    pub change_s: f64,
    /// Storage quota C of every store (1 to 2^31 - 1).
    #[arg(long, default_value_t = 1000, value_parser = crate::flags::quota)]
    pub quota: usize,
    /// Forgetting exponents of the equal-probability stores, comma-separated.
    #[arg(long, default_value = "1,0.9,0.5")]
    pub alphas: String,
    /// Half-lives of the half-life stores, seconds, comma-separated.
    #[arg(long, default_value = "60,300")]
    pub half_lives_s: String,
    /// Independent stores per policy, averaged.
    #[arg(long, default_value_t = 4)]
    pub store_seeds: u32,
    /// Also record the run as a ROS 2 bag (MCAP), as for `simulate weeds --bag`: the scans
    /// on /scan, the wheel odometry on /odom, the mount on /tf_static and the true pose on
    /// /ground_truth/pose; beside it RUN.grove.toml and RUN.truth.csv. Its directory must
    /// exist.
    #[arg(long, value_name = "RUN.mcap")]
    pub bag: Option<PathBuf>,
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
    /// Seed of the stores' subsampling alone (the same world, another draw of the stored
    /// observations: the spread of the bounded map's figures over it is the subsampling
    /// error).
    #[arg(long, default_value_t = 1)]
    pub store_seed: u64,
    /// Laps of the eight-shaped path [default: 1 for weeds, 10 for workers].
    #[arg(long)]
    pub laps: Option<u32>,
    /// Storage quota C, at least 20 (the maps are Botev's kde2d, which needs 20 stored
    /// observations) [default: 1000 for weeds, 10000 for workers].
    #[arg(long, allow_negative_numbers = true, value_parser = crate::flags::kde2d_quota)]
    pub quota: Option<usize>,
    /// Rows of the grove (the paper's 9 by default; fewer for a quick run).
    #[arg(long, default_value_t = 9)]
    pub rows: u32,
    /// Trees per row (the paper's 14 by default).
    #[arg(long, default_value_t = 14)]
    pub trees_per_row: u32,
    /// Cells per side of the common map grid (a power of two, 16..=4096).
    #[arg(long, default_value_t = 256, allow_negative_numbers = true, value_parser = crate::flags::grid_cells)]
    pub grid: usize,
    /// Also record the run as a ROS 2 bag (MCAP) for ROS tools and `grovemap map`: the laser
    /// scans on /scan (frame laser, ROS angles, no return +inf), the wheel odometry on /odom
    /// (odom -> base_link), the mount on /tf_static and the true pose on /ground_truth/pose
    /// (map); beside it RUN.grove.toml, the regular grove SLAM starts from, and RUN.truth.csv,
    /// the true sensor poses (for `grovemap slam --truth`). Its directory must exist.
    #[arg(long, value_name = "RUN.mcap")]
    pub bag: Option<PathBuf>,
    /// Observation effort recorded beside the bounded store and saved in its map files.
    #[command(flatten)]
    pub looks: LooksArgs,
}

/// Settings of the bounded store shared by the subcommands.
#[derive(Debug, Args, Clone)]
pub struct StoreArgs {
    /// Storage quota C (observations kept); "inf" keeps everything.
    #[arg(long, default_value = "10000")]
    pub quota: String,
    /// Forgetting exponent 0 < alpha <= 10 of the update p <- p (C/N)^alpha (1 = every observation
    /// equally likely to be kept; < 1 favours recent observations).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub alpha: f64,
    /// Forget on a time scale instead: keep the C observations with the largest keys
    /// lambda t - ln(-ln u), lambda = ln 2 / SECONDS (an old observation's weight halves every
    /// SECONDS of age). Not with --alpha.
    #[arg(
        long = "half-life-s",
        value_name = "SECONDS",
        conflicts_with = "alpha",
        allow_negative_numbers = true
    )]
    pub half_life_s: Option<f64>,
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
    #[arg(long, default_value = "0.3,0.3", allow_hyphen_values = true)]
    pub bandwidth: String,
    /// Heat map resolution, metres per pixel.
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true, value_parser = crate::flags::positive)]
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
    /// The TF transform PARENT,CHILD on /tf that gives a ROS 2 bag's robot poses, for other
    /// frame names (e.g. `odom_combined,base_link`) [default: odom -> base_link or
    /// base_footprint, namespaced or not, and without the flag an Odometry topic is taken
    /// whatever its frames; given, the transform is the only pose source].
    #[arg(long, value_name = "PARENT,CHILD", value_parser = crate::flags::frame_pair)]
    pub tf_odometry: Option<(String, String)>,
    /// The grove: a TOML file (a regular plantation: rows, spacing, heading, missing trees,
    /// corrections; or a list of trees) or a CSV of tree positions (x,y per line, world frame).
    /// Laser hits within trunk radius + delta of a tree are structure and not stored; the map
    /// keeps the grove. Without it every valid hit is out-of-structure (right for a log without
    /// trees, such as an office).
    #[arg(long, value_name = "GROVE.TOML|TREES.CSV")]
    pub grove: Option<PathBuf>,
    /// Trunk radius of the trees of a --grove CSV, metres (a TOML grove gives its own; with
    /// --append and no --grove the stored grove's applies).
    #[arg(long, default_value_t = 0.15, value_parser = crate::flags::non_negative, requires = "grove")]
    pub trunk_radius: f64,
    /// Classification threshold delta beyond the bark, metres (paper, Section 4); the map
    /// keeps it [default: 0.3; with --append the map's own, and another is refused].
    #[arg(long, value_parser = crate::flags::positive)]
    pub delta: Option<f64>,
    /// Store settings (not with --append: the map's own carry on).
    #[command(flatten)]
    pub store: StoreArgs,
    /// Kernel bandwidth stored with the map: "scott", "silverman" or "HX,HY" in metres
    /// [default: 0.2,0.2; with --append the map's own].
    #[arg(long, allow_hyphen_values = true)]
    pub bandwidth: Option<String>,
    /// Maximum range of scans whose log gives none (CARMEN FLASER), metres: readings at or
    /// above it are no return [default: the log's robot_front_laser_max, else 49.9].
    #[arg(long, value_parser = crate::parse::positive)]
    pub range_max: Option<f64>,
    /// Time between scans assumed when a log's time stamps are all zero, seconds.
    #[arg(long, default_value_t = 1.0, value_parser = crate::parse::positive)]
    pub nominal_period: f64,
    /// Frame rate of a pedestrian file, Hz [default: 15 for eth_univ, 25 for other ETH/UCY
    /// folders, 9 for the Edinburgh Forum].
    #[arg(long, value_parser = crate::parse::positive)]
    pub frame_rate: Option<f64>,
    /// Stop at the first malformed line instead of counting and skipping it.
    #[arg(long)]
    pub strict: bool,
    /// Run landmark EKF-SLAM from the grove and place the out-of-structure hits with the
    /// corrected pose (and the corrected trees). On by default when --grove is given;
    /// `--slam false` classifies with the log's own poses. Without --grove it does nothing.
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_value_t = true, default_missing_value = "true", action = clap::ArgAction::Set)]
    pub slam: bool,
    /// The map's default reconstruction grid, "X0,Y0,X1,Y1" in metres (world frame), kept in
    /// the map file so `render` and `export` cover these cells [default: none, or with
    /// --append the map's own].
    #[arg(long, value_name = "X0,Y0,X1,Y1", allow_hyphen_values = true, value_parser = crate::parse::window_arg)]
    pub grid: Option<String>,
    /// Cell size of --grid, metres.
    #[arg(long, default_value_t = 0.1, requires = "grid")]
    pub grid_resolution: f64,
    /// The map file to write (`-`: standard output).
    #[arg(long, value_name = "MAP", value_parser = crate::parse::output_file)]
    pub out: PathBuf,
    /// Continue the map already in --out: its store (p, quota, alpha, generator) carries on.
    #[arg(long, conflicts_with_all = ["quota", "alpha", "half_life_s", "seed", "looks_quota", "looks_per_m"])]
    pub append: bool,
    /// Observation effort (not with --append: the map's own looks, if any, carry on).
    #[command(flatten)]
    pub looks: LooksArgs,
    /// Seconds each scan stands for in the effort layer (its unit only: the presence does not
    /// depend on it).
    #[arg(long, default_value_t = 0.1)]
    pub scan_period: f64,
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
#[command(group(ArgGroup::new("input").required(true).args(["points", "map", "map_file"])))]
#[command(group(ArgGroup::new("asked").required(true).multiple(true).args(["at", "queries", "rect"])))]
pub struct QueryArgs {
    /// The map file to query, as in `info`, `render` and `export` (the same as --map).
    #[arg(value_name = "MAP", conflicts_with_all = ["quota", "alpha", "half_life_s", "seed", "period"])]
    pub map_file: Option<PathBuf>,
    /// CSV of observations: x,y and optionally t and tag per line (metres, seconds); a header line is allowed.
    #[arg(long)]
    pub points: Option<PathBuf>,
    /// A map file to query instead of building a map from --points (the store settings and
    /// --period then do not apply).
    #[arg(long, value_name = "MAP", conflicts_with_all = ["quota", "alpha", "half_life_s", "seed", "period"])]
    pub map: Option<PathBuf>,
    /// Store settings (the points are offered one line per period unless --period is set).
    #[command(flatten)]
    pub store: StoreArgs,
    /// Observations per sampling period when feeding the store.
    #[arg(long, default_value_t = 1)]
    pub period: usize,
    /// Kernel bandwidth: "scott", "silverman" or "HX,HY" in metres [default: scott with
    /// --points, the map's own with --map].
    #[arg(long, allow_hyphen_values = true)]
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
    /// A rectangle "X0,Y0,X1,Y1" whose object probability to print (repeatable; always from
    /// the hits layer).
    #[arg(long = "rect", value_name = "X0,Y0,X1,Y1", allow_hyphen_values = true, value_parser = crate::parse::rect_arg)]
    pub rect: Vec<String>,
    /// Which layer the point queries print.
    #[command(flatten)]
    pub layer: LayerArgs,
}

/// `grovemap soak`.
#[derive(Debug, Args)]
pub struct SoakArgs {
    /// Observations to stream.
    #[arg(long, default_value_t = 100_000_000)]
    pub observations: u64,
    /// Storage quota C (1 to 2^31 - 1).
    #[arg(long, default_value_t = 100_000, value_parser = crate::flags::quota)]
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
    /// Resident-memory samples over the run.
    #[arg(long, default_value_t = 1000)]
    pub samples: u64,
    /// Also write the figures and every (observations, RSS) sample here as JSON (`-`:
    /// standard output).
    #[arg(long, value_parser = crate::parse::output_file)]
    pub json: Option<PathBuf>,
}

/// How to lay out and fill the density grid of `render` and `export`.
#[derive(Debug, Args, Clone)]
pub struct GridArgs {
    /// Cell size of the grid, metres [default: the map's own grid when it has one and no
    /// --extent is given, else 0.1, or a quarter of the smaller bandwidth when that is
    /// coarser].
    #[arg(long)]
    pub resolution: Option<f64>,
    /// The area to cover "X0,Y0,X1,Y1" in metres (default: the map's own grid when it has one,
    /// else the stored points plus a margin of five bandwidths).
    #[arg(long, value_name = "X0,Y0,X1,Y1", allow_hyphen_values = true, value_parser = crate::parse::window_arg)]
    pub extent: Option<String>,
    /// Kernel bandwidth: "map" (the map file's own), "botev" (Botev's diffusion selector,
    /// kde2d), "scott", "silverman" or "HX,HY" in metres.
    #[arg(long, default_value = "map", allow_hyphen_values = true)]
    pub bandwidth: String,
    /// Which layer.
    #[command(flatten)]
    pub layer: LayerArgs,
}

/// Which map layer to use, and the parameters of the presence estimate.
#[derive(Debug, Args, Clone)]
pub struct LayerArgs {
    /// The layer: "hits" (the paper's density of hits, 1/m^2), "effort" (metre-seconds of free
    /// beam per m^2), "presence" (the chance that a look at a place finds an object, unknown
    /// where too few looks) or "confidence" (kernel-weighted count of stored hits and looks).
    /// All but "hits" need a map recorded with looks.
    #[arg(long, default_value = "hits")]
    pub layer: String,
    /// The beam stretch a look at a place covers, metres (the depth of the objects along a
    /// beam; a person about 0.3): the presence is h l / (h l + b).
    #[arg(long, default_value_t = 0.3)]
    pub look_length: f64,
    /// Places whose confidence is below this are unknown (not free) in the presence layer.
    #[arg(long, default_value_t = 5.0)]
    pub min_looks: f64,
}

/// Recording observation effort ("looks") along the free part of each beam.
#[derive(Debug, Args, Clone)]
pub struct LooksArgs {
    /// Do not record looks (the map then has only the paper's hits layer).
    #[arg(long)]
    pub no_looks: bool,
    /// Quota of the store of looks: looks kept ("inf" keeps everything).
    #[arg(long, default_value = "100000")]
    pub looks_quota: String,
    /// Expected looks drawn per metre of free beam.
    #[arg(long, default_value_t = 1.0)]
    pub looks_per_m: f64,
}

/// `grovemap render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// The map file.
    #[arg(value_name = "MAP")]
    pub map: PathBuf,
    /// The PNG to write (`-`: standard output).
    #[arg(long, value_parser = crate::parse::output_file)]
    pub out: PathBuf,
    /// The grid.
    #[command(flatten)]
    pub grid: GridArgs,
    /// Overlays, comma-separated: "contours" (at 25, 50, 75 % of the maximum). Trees and a
    /// trajectory come from --trees and --trajectory.
    #[arg(long, value_delimiter = ',')]
    pub overlay: Vec<String>,
    /// The trees to draw: a CSV of tree positions (x,y per line) or a grove TOML (as `map
    /// --grove` takes) [default: the map's grove, if any, e.g. from `grovemap map --grove`].
    #[arg(long, value_name = "TREES.CSV|GROVE.TOML")]
    pub trees: Option<PathBuf>,
    /// A CSV of a trajectory (x,y per line, in order) to draw; without --extent, the picture
    /// widens to hold it.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// Colour map: "viridis" or "white-red" (like the paper's figures).
    #[arg(long, default_value = "white-red")]
    pub colormap: String,
    /// Title above the map.
    #[arg(long, default_value = "")]
    pub title: String,
    /// The top of the colour scale: a value in the layer's units, or "Q%", the Q-th
    /// percentile of the cells shown (nearest rank; unknown cells left out), e.g. "99%" when
    /// a few peaks (a worker standing still) wash out the rest. Cells above it get the top
    /// colour and the colour bar names the peak [default: the peak of the cells shown].
    #[arg(long, value_name = "VALUE|Q%", allow_hyphen_values = true)]
    pub color_max: Option<String>,
    /// Zoom window "X0,Y0,X1,Y1" in metres (refused outside the picture's grid; a warning if it
    /// holds no stored observation).
    #[arg(long, value_name = "X0,Y0,X1,Y1", allow_hyphen_values = true, value_parser = crate::parse::window_arg)]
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
    /// Below this collision probability a cell has no speed limit (mask value 0). The hits
    /// layer's p is a share of the whole map's density (it sums to 1 over the map), so it is
    /// small on large maps: the default 0 gives every cell its formula's value (100 = full
    /// speed where p is negligible). A warning names the largest p when no cell is limited.
    #[arg(long, default_value_t = 0.0)]
    pub p_min: f64,
    /// The mask value of an unknown place (--layer presence: confidence below --min-looks): a
    /// percentage 1 to 100, or 0 for no limit [default: the mask's most cautious limit, that
    /// of p = 1]. Nav2's Speed Filter refuses unknown (-1) cells, so the mask has none.
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=100))]
    pub unknown_percent: Option<u8>,
    /// Side of the robot-sized square whose object probability sets each cell's limit, metres
    /// (positive; hits layer only).
    #[arg(long, default_value_t = 0.6, value_parser = crate::parse::positive)]
    pub robot_side: f64,
    /// Write the grid as CSV: a header `x_m,y_m,LAYER` (density_per_m2, effort_m_s_per_m2,
    /// presence or confidence), then one line per cell centre. With --layer presence,
    /// unknown cells (confidence below --min-looks) are NaN. `-`: standard output.
    #[arg(long, value_parser = crate::parse::output_file)]
    pub csv: Option<PathBuf>,
    /// Write the grid as a NumPy .npy file of f64 (shape (height, width), row 0 at the
    /// bottom). With --layer presence, unknown cells (confidence below --min-looks) are NaN.
    /// `-`: standard output.
    #[arg(long, value_parser = crate::parse::output_file)]
    pub npy: Option<PathBuf>,
    /// Write the stored observations themselves as CSV: a header `x,y,t,tag`, then one line
    /// per stored point (metres in the world frame, seconds, the 16-bit tag), in the store's
    /// order (`grovemap query --points` reads it back). Alone, it makes no grid. `-`: standard
    /// output.
    #[arg(long, value_name = "FILE.csv", value_parser = crate::parse::output_file)]
    pub points: Option<PathBuf>,
}

/// Datasets `grovemap slam` can read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Dataset {
    /// ACFR's Victoria Park (Sydney): dead reckoning, GPS and per-scan tree detections.
    VictoriaPark,
}

/// `grovemap slam`.
#[derive(Debug, Args)]
#[command(group(ArgGroup::new("source").required(true).args(["data", "input"])))]
pub struct SlamArgs {
    /// Which dataset layout --data holds.
    #[arg(
        long,
        value_enum,
        default_value = "victoria-park",
        conflicts_with = "input"
    )]
    pub dataset: Dataset,
    /// The dataset directory.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// A robot log instead of a dataset: CARMEN, scans CSV or ROS 2 MCAP bag (as for
    /// `grovemap map`). With --grove SLAM starts from that map; without, trunks of
    /// --trunk-radius are found on the raw scans and mapped as new landmarks.
    #[arg(long, value_name = "LOG")]
    pub input: Option<PathBuf>,
    /// The prior map of --input (optional): a grove TOML file or a CSV of tree positions
    /// (x,y), in the frame the log's odometry starts in (the filter starts at the first pose,
    /// exactly known). Without it the map is built from the scans, in the first pose's frame.
    #[arg(long, value_name = "GROVE.TOML|TREES.CSV", conflicts_with = "data")]
    pub grove: Option<PathBuf>,
    /// The format of --input [default: recognised from its first bytes and name].
    #[arg(long, conflicts_with = "data")]
    pub format: Option<String>,
    /// The scan topic of a ROS 2 bag [default: the first LaserScan topic].
    #[arg(long, conflicts_with = "data")]
    pub topic: Option<String>,
    /// The TF transform PARENT,CHILD on /tf that gives a ROS 2 bag's robot poses, for other
    /// frame names (e.g. `odom_combined,base_link`) [default: odom -> base_link or
    /// base_footprint, namespaced or not, and without the flag an Odometry topic is taken
    /// whatever its frames; given, the transform is the only pose source].
    #[arg(long, value_name = "PARENT,CHILD", value_parser = crate::flags::frame_pair, conflicts_with = "data")]
    pub tf_odometry: Option<(String, String)>,
    /// Trunk radius, metres: of the trees of a --grove CSV [default: 0.15] (a TOML grove
    /// gives its own), or, without --grove, of the trunks to detect on the raw scans
    /// [default: 0.1, an orchard trunk; radii within 30 % are accepted].
    #[arg(long, conflicts_with = "data")]
    pub trunk_radius: Option<f64>,
    /// The true sensor positions of --input, to score against: a CSV with a header naming
    /// t, x and y (`simulate slam --log` and `simulate --bag` write one, RUN.truth.csv), in
    /// the frame the log's poses are in. Each scan is matched to the truth row within 1 ms of
    /// its stamp; trajectory.csv gets truth_x,truth_y and summary.json the ATE (RMS position
    /// error) of dead reckoning and SLAM on the matched scans.
    #[arg(long, value_name = "TRUTH.csv", conflicts_with = "data")]
    pub truth: Option<PathBuf>,
    /// Add seeded Gaussian noise to the log's odometry (--input): each increment between
    /// scans gets errors of this fraction of its length and of its rotation (plus 0.01 rad
    /// per metre), accumulated into a dead-reckoning track that SLAM then uses; the log's own
    /// poses are kept as the reference, and both tracks are scored against them. For logs
    /// whose poses are already corrected (the Radish "-corrected" logs). From 0 to 1.
    #[arg(long, value_name = "FRACTION", conflicts_with = "data", value_parser = crate::flags::fraction)]
    pub add_odometry_noise: Option<f64>,
    /// Seed of --add-odometry-noise.
    #[arg(long, default_value_t = 1, conflicts_with = "data")]
    pub noise_seed: u64,
    /// Without --grove: the fewest consecutive beams a trunk may have (at least 2; with 2 the
    /// circle-fit residual test has no degree of freedom, only the width and occlusion tests
    /// apply). 3 suits fine scanners (0.25 to 0.5 degree); 2 lets a 1-degree scanner see
    /// trunks twice as far.
    #[arg(long, default_value_t = 3, conflicts_with = "data")]
    pub min_beams: u32,
    /// Without --grove: `off`, `auto` (fit the orchard's regular grid, heading, spacings and
    /// origin, to the mapped trunks, then take only trunks near a grid place for trees; the
    /// rest, weeds and posts of trunk size, go to the store) or `ROW,TREE` (the same with
    /// these spacings in metres, between rows and between trees along a row, e.g. `6,4`).
    #[arg(
        allow_hyphen_values = true,
        long,
        default_value = "off",
        value_name = "off|auto|ROW,TREE",
        conflicts_with = "data"
    )]
    pub grid: String,
    /// Classification threshold delta beyond the bark, metres (hits within it are tree hits,
    /// the detector's input).
    #[arg(long, default_value_t = 0.3, conflicts_with = "data")]
    pub delta: f64,
    /// Standard deviation of each prior tree's position per axis, metres (--input).
    #[arg(long, default_value_t = 0.15, conflicts_with = "data")]
    pub prior_sd: f64,
    /// Range standard deviation of a trunk detected in a scan, metres (--input).
    #[arg(long, default_value_t = 0.03, conflicts_with = "data")]
    pub detector_range_sd: f64,
    /// Bearing standard deviation of a trunk detected in a scan, degrees (--input).
    #[arg(long, default_value_t = 1.0, conflicts_with = "data")]
    pub detector_bearing_sd_deg: f64,
    /// Odometry error per metre travelled, metres, and per radian turned, radians (--input):
    /// a fraction from 0 to 1.
    #[arg(long, default_value_t = 0.05, conflicts_with = "data", value_parser = crate::flags::fraction)]
    pub odometry_sd_rel: f64,
    /// Do not map detections that match no prior tree as new landmarks (--input).
    #[arg(long, conflicts_with = "data")]
    pub no_new_landmarks: bool,
    /// Maximum range of scans whose log gives none (CARMEN FLASER), metres (--input).
    #[arg(long, conflicts_with = "data", value_parser = crate::parse::positive)]
    pub range_max: Option<f64>,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out/slam")]
    pub out: PathBuf,
    /// Stop after this many seconds of the log, a positive number (default: all of it).
    #[arg(long, value_parser = crate::parse::positive)]
    pub duration_s: Option<f64>,
    /// Range standard deviation of a detection, metres.
    #[arg(long, default_value_t = 0.5, conflicts_with = "input", value_parser = crate::flags::positive)]
    pub range_sd: f64,
    /// Bearing standard deviation of a detection, degrees.
    #[arg(long, default_value_t = 1.5, conflicts_with = "input", value_parser = crate::flags::positive)]
    pub bearing_sd_deg: f64,
    /// Encoder speed error, relative.
    #[arg(long, default_value_t = 0.05, conflicts_with = "input", value_parser = crate::flags::non_negative)]
    pub speed_sd_rel: f64,
    /// Encoder speed error, absolute, m/s per 25 ms sample.
    #[arg(long, default_value_t = 0.3, conflicts_with = "input", value_parser = crate::flags::non_negative)]
    pub speed_sd: f64,
    /// Steering angle error, degrees per 25 ms sample.
    #[arg(long, default_value_t = 3.0, conflicts_with = "input", value_parser = crate::flags::non_negative)]
    pub steering_sd_deg: f64,
    /// Detections farther than this are not used, metres [default: 40 for Victoria Park, 20
    /// for --input].
    #[arg(long)]
    pub max_range: Option<f64>,
    /// Association gate: chi-square quantile probability (2 degrees of freedom).
    #[arg(long, default_value_t = 0.99)]
    pub gate: f64,
    /// Squared Mahalanobis distance beyond which an unmatched detection may start a landmark.
    #[arg(long, default_value_t = 25.0)]
    pub new_landmark_chi2: f64,
    /// Sightings before a tentative landmark enters the state (at least 1: 1 adds a landmark
    /// at its first sighting).
    #[arg(long, default_value_t = 3, value_parser = crate::flags::sightings)]
    pub confirm_hits: u32,
    /// The laser's position ahead of the rear-axle centre, metres (default L + a = 3.78).
    #[arg(long, allow_negative_numbers = true, conflicts_with = "input")]
    pub laser_x: Option<f64>,
    /// The laser's position left of the centre line, metres (default b = 0.50).
    #[arg(long, allow_negative_numbers = true, conflicts_with = "input")]
    pub laser_y: Option<f64>,
    /// Largest GPS speed between consecutive fixes accepted as valid, m/s.
    #[arg(long, default_value_t = 8.0, conflicts_with = "input", value_parser = crate::flags::positive)]
    pub gps_max_speed: f64,
    /// Picture scale, pixels per metre, or 0 for no picture [default: 3 with --dataset
    /// (tracks.png); with --input a 1200-pixel-wide slam.png]. With --dataset, a picture over
    /// 8000 pixels on a side (a map over 7750) is refused before SLAM runs; with --input, a scale that would
    /// make slam.png narrower than 400 or wider than 20000 pixels is clamped, with a note.
    #[arg(long, value_parser = crate::parse::non_negative)]
    pub px_per_m: Option<f64>,
}
