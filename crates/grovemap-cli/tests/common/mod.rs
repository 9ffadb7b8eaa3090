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

/// The shared data sets' locator, one source for both crates' tests.
#[path = "../../../grovemap-io/tests/common/mod.rs"]
mod io_common;
#[allow(unused_imports)] // each test file uses what it needs
pub use io_common::shared_data;
