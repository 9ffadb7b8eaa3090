//! What the integration tests share (grovemap-cli's tests include this file too, by `#[path]`).

#![allow(dead_code)] // each test file uses what it needs

use std::path::PathBuf;

/// A file or directory of the shared data sets (`rel` below `shared/data`), or `None`, with a
/// note on standard error, when it is not on this machine: the tests that read it then skip.
///
/// The data sets are looked for in `$GROVEMAP_SHARED_DATA` when it is set, else in
/// `../shared/data` beside the repository (this crate's manifest directory is two below it).
///
/// With `GROVEMAP_REQUIRE_SHARED_DATA=1` (`.ci/run` sets it when the data sets are there) a
/// missing file fails the test instead: a skip would pass unseen, since `cargo test` shows a
/// passing test's standard error to no one.
pub fn shared_data(rel: &str) -> Option<PathBuf> {
    let root = match std::env::var_os("GROVEMAP_SHARED_DATA") {
        Some(d) => PathBuf::from(d),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    };
    let p = root.join(rel);
    if p.exists() {
        Some(p)
    } else {
        assert!(
            std::env::var_os("GROVEMAP_REQUIRE_SHARED_DATA").is_none_or(|v| v != "1"),
            "{} is absent and GROVEMAP_REQUIRE_SHARED_DATA=1 asks for the shared data sets",
            p.display()
        );
        eprintln!(
            "skipped: {} is absent (set GROVEMAP_SHARED_DATA to the shared data sets)",
            p.display()
        );
        None
    }
}
