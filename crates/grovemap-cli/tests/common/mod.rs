//! Running the `grovemap` binary from the integration tests.

#![allow(dead_code)] // each test file uses what it needs

use std::path::PathBuf;
use std::process::{Command, Output};

/// `grovemap args`, its status and output.
pub fn grovemap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_grovemap"))
        .args(args)
        .output()
        .expect("run grovemap")
}

/// `grovemap args`, asserted to succeed; its standard output.
pub fn grovemap_ok(args: &[&str]) -> String {
    let o = grovemap(args);
    assert!(
        o.status.success(),
        "grovemap {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A fresh, empty directory for one test (`tag` names the test file, `name` the test).
pub fn scratch_dir(tag: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grovemap-{tag}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create scratch directory");
    d
}

/// A file or directory of the shared data sets (`rel` below `shared/data`), or `None`, with a
/// note on standard error, when it is not on this machine: the tests that read it then skip.
///
/// The data sets are looked for in `$GROVEMAP_SHARED_DATA` when it is set, else in
/// `../shared/data` beside the repository (this crate's manifest directory is two below it).
pub fn shared_data(rel: &str) -> Option<PathBuf> {
    let root = match std::env::var_os("GROVEMAP_SHARED_DATA") {
        Some(d) => PathBuf::from(d),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    };
    let p = root.join(rel);
    if p.exists() {
        Some(p)
    } else {
        eprintln!(
            "skipped: {} is absent (set GROVEMAP_SHARED_DATA to the shared data sets)",
            p.display()
        );
        None
    }
}
