//! # grovemap-io
//!
//! Bytes in and out for [`grovemap`]: the map file (a whole [`grovemap::ObjectMap`], versioned
//! and checksummed; see [`save_map`]), point CSV files, PNG heat maps, and the atomic file
//! writes every output goes through (a crash mid-write leaves the previous file intact).

mod atomic;
mod colormap;
mod csv;
mod error;
mod heatmap;
mod mapfile;

pub use atomic::write_atomic;
pub use colormap::viridis;
pub use csv::{parse_points_csv, read_points_csv, write_observations_csv};
pub use error::{Error, Result};
pub use heatmap::write_heatmap_png;
pub use mapfile::{MAP_FORMAT_VERSION, MAP_MAGIC, decode_map, encode_map, load_map, save_map};
