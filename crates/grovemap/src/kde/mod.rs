//! Kernel density estimation: the Gaussian kernel, point densities, area probabilities and
//! bandwidth rules (paper, Section 2).

mod bandwidth;
mod density;
mod kernel;

pub use bandwidth::BandwidthRule;
pub use density::Kde;
pub use kernel::{Accuracy, Bandwidth, exp_neg};
