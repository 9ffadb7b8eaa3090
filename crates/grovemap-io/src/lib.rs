//! # grovemap-io
//!
//! Bytes in and out for [`grovemap`]: point CSV files, PNG heat maps and track pictures, the
//! Victoria Park dataset reader ([`victoria`]), and the atomic file
//! writes every output goes through (a crash mid-write leaves the previous file intact).

mod atomic;
mod colormap;
mod csv;
mod error;
mod heatmap;
mod tracks;
pub mod victoria;

pub use atomic::write_atomic;
pub use colormap::viridis;
pub use csv::{parse_points_csv, read_points_csv, write_observations_csv};
pub use error::{Error, Result};
pub use heatmap::write_heatmap_png;
pub use tracks::{TrackLayer, write_tracks_png};
