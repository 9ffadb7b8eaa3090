//! # grovemap-io
//!
//! Bytes in and out for [`grovemap`]: the map file (a whole [`grovemap::ObjectMap`], versioned
//! and checksummed; see [`save_map`]), point CSV files, density grids as PNG heat maps,
//! publication plots and track pictures, robot logs in (CARMEN, a scans CSV, pedestrian
//! trajectories, ROS 2 MCAP bags; see [`LogReader`]), the Victoria Park dataset reader ([`victoria`]), CSV and
//! NumPy `.npy`, Nav2 speed masks, and the atomic file writes every output goes through (a
//! crash mid-write leaves the previous file intact).

mod atomic;
mod chart;
mod colormap;
mod contour;
mod csv;
mod error;
mod grid;
mod grove;
mod heatmap;
mod log;
mod mapfile;
mod nav2;
mod npy;
mod plot;
mod tracks;
pub mod victoria;

pub use atomic::{AtomicFile, ensure_not_an_input, write_atomic};
pub use chart::{LineChart, Series, render_line_chart};
pub use colormap::{Colormap, viridis};
pub use contour::contour_segments;
pub use csv::{parse_points_csv, read_points_csv, write_observations_csv};
pub use error::{Error, Result};
pub use grid::{write_grid_csv, write_grid_csv_column, write_grid_npy};
pub use grove::{format_grove_toml, parse_grove_toml, read_grove};
pub use heatmap::write_heatmap_png;
pub use log::rosbag;
pub use log::{
    BeamLayout, CLOCK_GLITCH_CONFIRM, ClockGlitch, DEFAULT_CARMEN_RANGE_MAX_M, FrameRate,
    LogFormat, LogOptions, LogProblem, LogReader, LogRecord, LogReport, MAX_COORDINATE_M,
    MAX_GLITCH_BURST, MAX_HEADING_RAD, MAX_HELD_RECORDS, MAX_LINE_BYTES, MAX_REPORTED_PROBLEMS,
    MAX_REPORTED_TRANSFORMS, MAX_TIME_S, OdomRecord, PeopleByFrame, PersonRecord, ProblemKind,
    ScanRecord, UNUSABLE_RATIO, sniff_format, write_scan_csv_header, write_scan_csv_line,
};
pub use mapfile::{
    MAP_FORMAT_VERSION, MAP_MAGIC, decode_map, encode_map, load_map, load_map_and_skipped, save_map,
};
pub use nav2::{
    SpeedMaskFiles, SpeedMaskParams, UNKNOWN_MASK_VALUE, check_speed_mask_settings,
    collision_probability_grid, speed_limit_percent, write_nav2_speed_mask,
};
pub use npy::{NpyArray, parse_npy_f64, read_npy_f64, write_npy_f64};
pub use plot::{
    ContourLevels, PlotOptions, RgbImage, render_heatmap, render_heatmap_rgb, render_side_by_side,
};
pub use tracks::{TRACKS_MAX_MAP_PX, TrackLayer, write_tracks_png};
