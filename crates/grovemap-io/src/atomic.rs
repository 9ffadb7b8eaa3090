//! Atomic file replacement: temporary file, fsync, rename, fsync of the directory.

use std::fs::{self, File};
use std::io::Write as _;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{Error, Result};

/// Writes a file atomically: `fill` writes the contents into a temporary file beside `path`,
/// which is flushed to disk and then renamed over `path`. A crash at any point leaves either
/// the old file or the new one, never a mix; on error the temporary file is removed.
///
/// The temporary file is `.NAME.tmp-PID-K` (PID the process, K a per-process counter, so
/// concurrent saves never share one). A process killed mid-save leaves its temporary file
/// behind; on Linux the next successful save of the same `path` removes those whose process
/// is gone.
///
/// ```
/// use std::io::Write as _;
/// let dir = std::env::temp_dir().join(format!("grovemap-doc-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let path = dir.join("hello.txt");
/// grovemap_io::write_atomic(&path, |w| w.write_all(b"hello")).unwrap();
/// assert_eq!(std::fs::read(&path).unwrap(), b"hello");
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn write_atomic(
    path: &Path,
    fill: impl FnOnce(&mut std::io::BufWriter<&mut File>) -> std::io::Result<()>,
) -> Result<()> {
    let io = |action: &'static str, p: &Path| {
        let p = p.to_path_buf();
        move |source| Error::Io {
            action,
            source,
            path: p,
        }
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => Path::new(".").to_path_buf(),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".to_owned());
    let prefix = format!(".{name}.tmp-");
    let k = SAVES.fetch_add(1, Ordering::Relaxed);
    let tmp = dir.join(format!("{prefix}{}-{k}", std::process::id()));
    let result = (|| {
        let mut file = File::create(&tmp).map_err(io("creating", &tmp))?;
        {
            let mut w = std::io::BufWriter::new(&mut file);
            fill(&mut w).map_err(io("writing", &tmp))?;
            w.flush().map_err(io("writing", &tmp))?;
        }
        file.sync_all().map_err(io("syncing", &tmp))?;
        fs::rename(&tmp, path).map_err(io("renaming over", path))?;
        // Make the rename itself durable.
        if let Ok(d) = File::open(&dir) {
            let _ = d.sync_all();
        }
        remove_stale(&dir, &prefix);
        Ok(())
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Saves started by this process: the `K` of the temporary file names.
static SAVES: AtomicU64 = AtomicU64::new(0);

/// Removes `dir/PREFIX PID-K` files left by processes that no longer run (best effort; Linux
/// only, where `/proc/PID` tells whether a process runs).
fn remove_stale(dir: &Path, prefix: &str) {
    if !cfg!(target_os = "linux") {
        return;
    }
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    let me = std::process::id();
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(rest) = name.to_str().and_then(|n| n.strip_prefix(prefix)) else {
            continue;
        };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<u32>().ok()) else {
            continue;
        };
        if pid != me && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = fs::remove_file(e.path());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dead_process_temporary_file_goes_at_the_next_save() {
        let dir = std::env::temp_dir().join(format!("grovemap-atomic-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join("map.grovemap");
        // pid_max on Linux is at most 2^22: no process has this id.
        let stale = dir.join(".map.grovemap.tmp-999999999");
        let alive = dir.join(format!(".map.grovemap.tmp-{}-77", std::process::id()));
        let other = dir.join(".other.tmp-999999999");
        for p in [&stale, &alive, &other] {
            fs::write(p, b"half a map").unwrap();
        }
        write_atomic(&path, |w| w.write_all(b"new")).unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"new");
        assert_eq!(stale.exists(), !cfg!(target_os = "linux"));
        assert!(alive.exists(), "a running process's file is left alone");
        assert!(other.exists(), "another file's temporaries are left alone");
        fs::remove_dir_all(&dir).unwrap();
    }
}
