//! Atomic file replacement: temporary file, fsync, rename, fsync of the directory; symlinks
//! followed to their final target; FIFOs and devices written directly.

use std::fs::{self, File};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{Error, Result};

/// Writes a file atomically: `fill` writes the contents into a temporary file beside `path`,
/// which is flushed to disk and then renamed over `path`. A crash at any point leaves either
/// the old file or the new one, never a mix; on error the temporary file is removed.
///
/// What `path` is decides how it is written:
///
/// - **A regular file, or nothing yet**: the atomic replacement above.
/// - **A symbolic link** (or a chain of them): the link is kept and its final target is
///   replaced atomically (the temporary file goes beside the target, so the rename stays on
///   one file system). A dangling link's target is created.
/// - **Something that exists and is not a regular file** (a FIFO, a character device such as
///   `/dev/null`, a terminal, a socket): opened and written directly, streaming, without a
///   temporary file or rename (there is nothing to replace atomically, and replacing it
///   would destroy it). Such a write is not atomic: a failure can leave part of the output.
/// - **A file-descriptor alias** (`/dev/stdout`, `/dev/stderr`, `/dev/fd/N`,
///   `/proc/self/fd/N`, or a link to one): written directly, appending, to whatever the
///   descriptor is (a pipe, a terminal, or a file the shell opened with `>` or `>>`).
/// - **A directory**: an error.
///
/// The new file keeps the old one's permissions, and its owner and group where the process
/// may set them (as root, or when they are its own). Being a new file, it is not another
/// name's hard link any more: a hard link to the old file keeps the old contents.
///
/// Errors name `path` as given (never the temporary file).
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
    let io = |action: &'static str| io_error(action, path);
    let target = match destination(path).map_err(io("saving"))? {
        Destination::Direct { append } => return write_direct(path, append, fill),
        Destination::Replace(t) => t,
    };
    let staged = Staged::new(&target);
    let result = (|| {
        let mut file = File::create(&staged.tmp).map_err(io("saving"))?;
        {
            let mut w = std::io::BufWriter::new(&mut file);
            fill(&mut w).map_err(io("writing"))?;
            w.flush().map_err(io("writing"))?;
        }
        staged.commit(file, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&staged.tmp);
    }
    result
}

/// The temporary file of an atomic save of `target`, beside it (see [`write_atomic`]).
#[derive(Debug)]
struct Staged {
    target: PathBuf,
    dir: PathBuf,
    prefix: String,
    tmp: PathBuf,
}

impl Staged {
    fn new(target: &Path) -> Self {
        let dir = match target.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => Path::new(".").to_path_buf(),
        };
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "out".to_owned());
        let prefix = format!(".{name}.tmp-");
        let k = SAVES.fetch_add(1, Ordering::Relaxed);
        let tmp = dir.join(format!("{prefix}{}-{k}", std::process::id()));
        Self {
            target: target.to_path_buf(),
            dir,
            prefix,
            tmp,
        }
    }

    /// Syncs the written temporary `file` and renames it over the target (errors name `path`,
    /// the path as the caller gave it).
    fn commit(&self, file: File, path: &Path) -> Result<()> {
        let io = |action: &'static str| io_error(action, path);
        // The new file takes the old one's permissions (a private map stays private) and,
        // where this process may give them, its owner and group.
        if let Ok(old) = fs::metadata(&self.target) {
            #[cfg(unix)]
            {
                use std::os::unix::fs::MetadataExt as _;
                let _ = std::os::unix::fs::fchown(&file, Some(old.uid()), Some(old.gid()));
            }
            file.set_permissions(old.permissions())
                .map_err(io("saving"))?;
        }
        file.sync_all().map_err(io("syncing"))?;
        drop(file);
        fs::rename(&self.tmp, &self.target).map_err(io("replacing"))?;
        // Make the rename itself durable.
        if let Ok(d) = File::open(&self.dir) {
            let _ = d.sync_all();
        }
        remove_stale(&self.dir, &self.prefix);
        Ok(())
    }
}

/// A file written atomically as a stream, for outputs written while a long job runs (a ROS 2
/// bag of a simulation): the bytes go to a temporary file beside the path, which
/// [`AtomicFile::commit`] syncs and renames over it; dropped without a commit (an error, a
/// panic), the temporary file is removed and the old file stays as it was. It is [`Write`](std::io::Write)
/// and [`Seek`](std::io::Seek) (buffered).
///
/// Unlike [`write_atomic`] it needs a regular file (or a link to one, replaced as
/// [`write_atomic`] replaces it): a FIFO, a device or `/dev/stdout` is an error, since a
/// streaming writer may seek.
///
/// ```
/// use std::io::Write as _;
/// let dir = std::env::temp_dir().join(format!("grovemap-doc-af-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let path = dir.join("run.mcap");
/// std::fs::write(&path, b"old").unwrap();
/// let mut f = grovemap_io::AtomicFile::create(&path).unwrap();
/// f.write_all(b"new").unwrap();
/// drop(f); // not committed: the old file stays
/// assert_eq!(std::fs::read(&path).unwrap(), b"old");
/// let mut f = grovemap_io::AtomicFile::create(&path).unwrap();
/// f.write_all(b"new").unwrap();
/// f.commit().unwrap();
/// assert_eq!(std::fs::read(&path).unwrap(), b"new");
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
#[derive(Debug)]
pub struct AtomicFile {
    path: PathBuf,
    staged: Staged,
    file: Option<std::io::BufWriter<File>>,
}

impl AtomicFile {
    /// Starts the temporary file of `path`.
    ///
    /// Errors: `path` is a directory, a FIFO, a device or a descriptor alias; the temporary
    /// file cannot be created.
    pub fn create(path: &Path) -> Result<Self> {
        let io = |action: &'static str| io_error(action, path);
        let target = match destination(path).map_err(io("saving"))? {
            Destination::Replace(t) => t,
            Destination::Direct { .. } => {
                return Err(io("saving")(std::io::Error::new(
                    std::io::ErrorKind::Unsupported,
                    "not a regular file: this output is written with seeks, so it needs a file",
                )));
            }
        };
        let staged = Staged::new(&target);
        let file = File::create(&staged.tmp).map_err(io("saving"))?;
        Ok(Self {
            path: path.to_path_buf(),
            staged,
            file: Some(std::io::BufWriter::new(file)),
        })
    }

    fn inner(&mut self) -> std::io::Result<&mut std::io::BufWriter<File>> {
        self.file
            .as_mut()
            .ok_or_else(|| std::io::Error::other("the atomic file is already committed"))
    }

    /// Flushes, syncs and renames the temporary file over the path.
    ///
    /// Errors: writing, syncing or renaming fails (the temporary file is then removed and the
    /// old file left as it was).
    pub fn commit(mut self) -> Result<()> {
        let io = |action: &'static str| io_error(action, &self.path);
        let Some(w) = self.file.take() else {
            return Ok(());
        };
        let result = w
            .into_inner()
            .map_err(|e| io("writing")(e.into_error()))
            .and_then(|file| self.staged.commit(file, &self.path));
        if result.is_err() {
            let _ = fs::remove_file(&self.staged.tmp);
        }
        result
    }
}

impl std::io::Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.inner()?.write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner()?.flush()
    }
}

impl std::io::Seek for AtomicFile {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        self.inner()?.seek(pos)
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.file.take().is_some() {
            let _ = fs::remove_file(&self.staged.tmp);
        }
    }
}

/// The [`Error::Io`] for `action` on `path` (the path as the caller gave it), from an
/// `io::Error`.
fn io_error(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> Error {
    let path = path.to_path_buf();
    move |source| Error::Io {
        action,
        source,
        path,
    }
}

/// How [`write_atomic`] writes a path.
enum Destination {
    /// Open the path and write into it (a FIFO, a device; `append` for `/dev/stdout`).
    Direct {
        /// Open in append mode (a descriptor alias, which may be a file opened with `>>`).
        append: bool,
    },
    /// Replace this regular file (the path itself, or the final target of its links).
    Replace(PathBuf),
}

/// Most symbolic links followed before giving up (Linux's own limit).
const MAX_LINKS: usize = 40;

/// What `path` is, following symbolic links: see [`write_atomic`].
fn destination(path: &Path) -> std::io::Result<Destination> {
    if is_descriptor_alias(path) {
        return Ok(Destination::Direct { append: true });
    }
    let mut p = path.to_path_buf();
    for _ in 0..MAX_LINKS {
        let meta = match fs::symlink_metadata(&p) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Ok(Destination::Replace(p));
            }
            Err(e) => return Err(e),
        };
        let kind = meta.file_type();
        if kind.is_symlink() {
            let next = fs::read_link(&p)?;
            p = match p.parent() {
                Some(d) if next.is_relative() => d.join(next),
                _ => next,
            };
            if is_descriptor_alias(&p) {
                return Ok(Destination::Direct { append: true });
            }
        } else if kind.is_file() {
            return Ok(Destination::Replace(p));
        } else if kind.is_dir() {
            return Err(std::io::Error::new(
                std::io::ErrorKind::IsADirectory,
                "it is a directory, not a file",
            ));
        } else {
            return Ok(Destination::Direct { append: false });
        }
    }
    Err(std::io::Error::new(
        std::io::ErrorKind::InvalidInput,
        format!("more than {MAX_LINKS} symbolic links"),
    ))
}

/// Whether `p` names an open file descriptor rather than a file: `/dev/stdin`,
/// `/dev/stdout`, `/dev/stderr`, `/dev/fd/...` or `/proc/.../fd/...`.
fn is_descriptor_alias(p: &Path) -> bool {
    ["/dev/stdin", "/dev/stdout", "/dev/stderr"]
        .iter()
        .any(|a| p == Path::new(a))
        || p.starts_with("/dev/fd")
        || (p.starts_with("/proc") && p.components().any(|c| c.as_os_str() == "fd"))
}

/// Writes into `path` as it is (a FIFO, a device, a descriptor): streaming, no temporary
/// file.
fn write_direct(
    path: &Path,
    append: bool,
    fill: impl FnOnce(&mut std::io::BufWriter<&mut File>) -> std::io::Result<()>,
) -> Result<()> {
    let io = |action: &'static str| io_error(action, path);
    let mut file = fs::OpenOptions::new()
        .write(true)
        .append(append)
        .open(path)
        .map_err(io("opening"))?;
    let mut w = std::io::BufWriter::new(&mut file);
    fill(&mut w).map_err(io("writing"))?;
    w.flush().map_err(io("writing"))
}

/// Errors if `output` is the same file as one of `inputs` (the same device and inode on Unix,
/// else the same canonical path), so that writing it would destroy an input before or while
/// it is read. An `output` that does not exist yet is never an input. Symbolic and hard links
/// to an input count as the input.
///
/// ```
/// let dir = std::env::temp_dir().join(format!("grovemap-doc-same-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let log = dir.join("run.log");
/// std::fs::write(&log, b"scan").unwrap();
/// assert!(grovemap_io::ensure_not_an_input(&dir.join("./run.log"), &[&log]).is_err());
/// assert!(grovemap_io::ensure_not_an_input(&dir.join("map.grovemap"), &[&log]).is_ok());
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn ensure_not_an_input(output: &Path, inputs: &[&Path]) -> Result<()> {
    for input in inputs {
        if same_file(output, input) {
            return Err(Error::OutputIsInput {
                input: input.to_path_buf(),
                path: output.to_path_buf(),
            });
        }
    }
    Ok(())
}

/// Whether two paths name one existing file.
fn same_file(a: &Path, b: &Path) -> bool {
    let (Ok(ma), Ok(mb)) = (fs::metadata(a), fs::metadata(b)) else {
        return false;
    };
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt as _;
        ma.dev() == mb.dev() && ma.ino() == mb.ino()
    }
    #[cfg(not(unix))]
    {
        let _ = (ma, mb);
        matches!((fs::canonicalize(a), fs::canonicalize(b)), (Ok(x), Ok(y)) if x == y)
    }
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

    #[cfg(unix)]
    #[test]
    fn a_replaced_file_keeps_its_permissions() {
        use std::os::unix::fs::PermissionsExt as _;
        let dir = std::env::temp_dir().join(format!("grovemap-perm-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join("private.grovemap");
        for mode in [0o600, 0o640, 0o444] {
            let _ = fs::remove_file(&path);
            fs::write(&path, b"old").unwrap();
            fs::set_permissions(&path, fs::Permissions::from_mode(mode)).unwrap();
            write_atomic(&path, |w| w.write_all(b"new")).unwrap();
            assert_eq!(fs::read(&path).unwrap(), b"new");
            let got = fs::metadata(&path).unwrap().permissions().mode() & 0o777;
            assert_eq!(got, mode, "mode {mode:o} became {got:o}");
            let mut f = AtomicFile::create(&path).unwrap();
            f.write_all(b"streamed").unwrap();
            f.commit().unwrap();
            let got = fs::metadata(&path).unwrap().permissions().mode() & 0o777;
            assert_eq!(got, mode, "streamed: mode {mode:o} became {got:o}");
        }
        fs::remove_dir_all(&dir).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn a_streaming_file_needs_a_regular_file_and_follows_links() {
        let err = AtomicFile::create(Path::new("/dev/null")).unwrap_err();
        let source = std::error::Error::source(&err).map(ToString::to_string);
        assert!(err.to_string().contains("/dev/null"), "{err}");
        assert!(source.is_some_and(|s| s.contains("not a regular file")));
        let dir = scratch("streaming");
        let target = dir.join("real.mcap");
        fs::write(&target, b"old").unwrap();
        let link = dir.join("link.mcap");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        let mut f = AtomicFile::create(&link).unwrap();
        f.write_all(b"new bag").unwrap();
        f.commit().unwrap();
        assert!(is_link(&link));
        assert_eq!(fs::read(&target).unwrap(), b"new bag");
        assert_eq!(
            fs::read_dir(&dir).unwrap().count(),
            2,
            "no temporary file left"
        );
        fs::remove_dir_all(&dir).unwrap();
    }

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("grovemap-atomic-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[cfg(unix)]
    fn is_link(p: &Path) -> bool {
        fs::symlink_metadata(p).unwrap().file_type().is_symlink()
    }

    #[cfg(unix)]
    #[test]
    fn issue_6_a_symlink_is_kept_and_its_target_replaced() {
        let dir = scratch("symlink");
        fs::create_dir_all(dir.join("linkt")).unwrap();
        let target = dir.join("linkt/target.csv");
        fs::write(&target, b"old").unwrap();
        let link = dir.join("link.csv");
        std::os::unix::fs::symlink("linkt/target.csv", &link).unwrap();
        // A chain of two links.
        let link2 = dir.join("link2.csv");
        std::os::unix::fs::symlink(&link, &link2).unwrap();
        write_atomic(&link2, |w| w.write_all(b"new")).unwrap();
        assert!(is_link(&link));
        assert!(is_link(&link2));
        assert_eq!(fs::read(&target).unwrap(), b"new");
        // No temporary file left beside the link or the target.
        for d in [&dir, &dir.join("linkt")] {
            for e in fs::read_dir(d).unwrap() {
                let n = e.unwrap().file_name();
                assert!(!n.to_string_lossy().contains(".tmp-"), "{n:?} left behind");
            }
        }
        // A dangling link: its target is created, the link kept.
        let dangling = dir.join("dangling.csv");
        std::os::unix::fs::symlink("linkt/new.csv", &dangling).unwrap();
        write_atomic(&dangling, |w| w.write_all(b"made")).unwrap();
        assert!(is_link(&dangling));
        assert_eq!(fs::read(dir.join("linkt/new.csv")).unwrap(), b"made");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn issue_6_a_fifo_is_written_not_replaced() {
        let dir = scratch("fifo");
        let fifo = dir.join("pipe");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(made.success());
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || fs::read(&fifo).unwrap())
        };
        write_atomic(&fifo, |w| w.write_all(b"streamed")).unwrap();
        assert_eq!(reader.join().unwrap(), b"streamed");
        use std::os::unix::fs::FileTypeExt as _;
        assert!(fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn issue_6_a_link_to_a_device_writes_into_the_device() {
        let dir = scratch("device");
        let link = dir.join("null.csv");
        std::os::unix::fs::symlink("/dev/null", &link).unwrap();
        write_atomic(&link, |w| w.write_all(b"gone")).unwrap();
        assert!(is_link(&link));
        use std::os::unix::fs::FileTypeExt as _;
        assert!(
            fs::metadata("/dev/null")
                .unwrap()
                .file_type()
                .is_char_device()
        );
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn issue_12_errors_name_the_requested_path() {
        let dir = scratch("names");
        fs::write(dir.join("afile"), b"x").unwrap();
        let path = dir.join("afile/x.grovemap");
        let msg = write_atomic(&path, |w| w.write_all(b"new"))
            .unwrap_err()
            .to_string();
        assert!(msg.contains(&*path.to_string_lossy()), "{msg}");
        assert!(!msg.contains(".tmp-"), "{msg}");
        // The OS's reason is the error's source (printed once by anyhow's chain).
        let e = write_atomic(&dir, |w| w.write_all(b"new")).unwrap_err();
        let msg = format!(
            "{e}: {}",
            std::error::Error::source(&e).map_or(String::new(), ToString::to_string)
        );
        assert!(msg.contains("directory"), "{msg}");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn issue_7_an_output_that_is_an_input_is_refused() {
        let dir = scratch("same");
        let log = dir.join("same.log");
        fs::write(&log, b"scan").unwrap();
        let err = ensure_not_an_input(&log, &[Path::new("other"), &log]).unwrap_err();
        assert!(matches!(err, Error::OutputIsInput { .. }), "{err}");
        // Another spelling of the same file, and a link to it.
        assert!(ensure_not_an_input(&dir.join("./same.log"), &[&log]).is_err());
        #[cfg(unix)]
        {
            let link = dir.join("link.log");
            std::os::unix::fs::symlink(&log, &link).unwrap();
            assert!(ensure_not_an_input(&link, &[&log]).is_err());
        }
        // An output not written yet, or another file, is fine.
        assert!(ensure_not_an_input(&dir.join("map.grovemap"), &[&log]).is_ok());
        fs::write(dir.join("b"), b"scan").unwrap();
        assert!(ensure_not_an_input(&dir.join("b"), &[&log]).is_ok());
        fs::remove_dir_all(&dir).unwrap();
    }
}
