//! Benchmarks of Botev's kde2d (bandwidth selection and density) on 10^5 points.
fn main() {}
