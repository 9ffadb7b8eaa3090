//! Kernel density estimation: the Gaussian kernel, point densities, area probabilities,
//! bandwidth rules (paper, Section 2), fixed-bandwidth grid estimates and Botev's diffusion
//! KDE (`kde2d`) for whole-map reconstruction.

mod bandwidth;
mod density;
mod grid;
mod kde2d;
mod kernel;
mod psi_expansion;
mod simd;
mod snapshot;

pub use bandwidth::BandwidthRule;
pub(crate) use density::for_each_row_block;
pub use density::{Kde, SNAPSHOT_MIN_QUERIES};
pub use grid::{DensityGrid, GridKde, GridSpec, MAX_GRID_CELLS, bounding_box};
pub use kde2d::{
    Binning, CELL_PER_BANDWIDTH, KDE2D_MAX_N, KDE2D_MIN_N, KDE2D_MIN_POINTS, Kde2dResult,
    botev_limits, kde2d, kde2d_cell_means, kde2d_store, kde2d_with, release_grid_spares,
};
pub use kernel::{Accuracy, Bandwidth, exp_neg};
pub use snapshot::KdeSnapshot;
