//! A rosbag2 bag as given on the command line: the bag directory, its `metadata.yaml`, or one
//! storage file (`.db3`, `.mcap`), resolved to the storage and the files to read.
//!
//! `metadata.yaml` is read by a small line scanner, not a YAML library: rosbag2 (yaml-cpp)
//! and `rosbags` (ruamel) write it in block style, and only five scalar fields and one list
//! are needed: `storage_identifier`, `compression_format`, `compression_mode`,
//! `relative_file_paths` and each topic's `name`, `type` and `serialization_format`. The
//! storage file itself stays the authority on topics and formats; the metadata is checked
//! against it.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The name of a rosbag2 bag's metadata file.
pub const METADATA_FILE: &str = "metadata.yaml";

/// The storage of a bag.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Storage {
    /// `sqlite3`: `.db3` files.
    Sqlite3,
    /// `mcap`: `.mcap` files.
    Mcap,
}

/// One topic as `metadata.yaml` describes it (checked against the `.db3` topics table).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
#[cfg_attr(not(feature = "db3"), allow(dead_code))]
pub(crate) struct MetaTopic {
    pub(crate) name: String,
    pub(crate) type_name: String,
    pub(crate) serialization_format: String,
}

/// The fields of `metadata.yaml` that are used.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub(crate) struct Metadata {
    pub(crate) storage_identifier: Option<String>,
    pub(crate) compression_format: Option<String>,
    pub(crate) compression_mode: Option<String>,
    pub(crate) relative_file_paths: Vec<String>,
    pub(crate) topics: Vec<MetaTopic>,
}

/// A YAML scalar without its quotes.
fn scalar(v: &str) -> String {
    let v = v.trim();
    let unquoted = v
        .strip_prefix('\'')
        .and_then(|s| s.strip_suffix('\''))
        .or_else(|| v.strip_prefix('"').and_then(|s| s.strip_suffix('"')));
    match unquoted {
        Some(s) => s.to_owned(),
        None if v == "~" || v == "null" => String::new(),
        None => v.to_owned(),
    }
}

/// The first YAML syntax error of `text` that the line scanner can see, as "line L, column C:
/// what": a flow collection (`[`, `{`) or a quoted scalar that is never closed, a closing
/// bracket that closes nothing or the wrong bracket, a tab in the indentation. Only these;
/// anything subtler is left to the fields' own checks. `O(len)`.
pub(crate) fn yaml_syntax_error(text: &str) -> Option<String> {
    // Open flow collections and an open quoted scalar: the character and where it is.
    let mut open: Vec<(char, usize, usize)> = Vec::new();
    let mut quote: Option<(char, usize, usize)> = None;
    for (i, line) in text.lines().enumerate() {
        let ln = i + 1;
        if quote.is_none() && open.is_empty() {
            let indent: String = line.chars().take_while(|c| c.is_whitespace()).collect();
            if let Some(k) = indent.find('\t') {
                return Some(format!(
                    "line {ln}, column {}: a tab in the indentation (YAML indents with spaces)",
                    k + 1
                ));
            }
        }
        // Whether a value may start here: at the start of a line, after `: `, `- `, or in a
        // flow collection after its opening bracket or a comma.
        let mut value_start = true;
        let mut prev = ' ';
        let mut chars = line.char_indices().peekable();
        while let Some((byte, c)) = chars.next() {
            let col = line[..byte].chars().count() + 1;
            let next = chars.peek().map_or(' ', |&(_, n)| n);
            if let Some((q, ..)) = quote {
                match (q, c) {
                    ('"', '\\') => {
                        chars.next();
                    }
                    ('\'', '\'') if next == '\'' => {
                        chars.next();
                    }
                    _ if c == q => {
                        quote = None;
                        value_start = false;
                    }
                    _ => {}
                }
                prev = c;
                continue;
            }
            match c {
                '#' if prev.is_whitespace() => break,
                '"' | '\'' if value_start => quote = Some((c, ln, col)),
                '[' | '{' if value_start || !open.is_empty() => {
                    open.push((c, ln, col));
                    value_start = true;
                }
                ']' | '}' if value_start || !open.is_empty() => {
                    let want = if c == ']' { '[' } else { '{' };
                    match open.pop() {
                        Some((o, ..)) if o == want => value_start = false,
                        Some((o, l, k)) => {
                            return Some(format!(
                                "line {ln}, column {col}: {c:?} closes the {o:?} of line {l}, column {k}"
                            ));
                        }
                        None => {
                            return Some(format!("line {ln}, column {col}: {c:?} closes nothing"));
                        }
                    }
                }
                ',' if !open.is_empty() => value_start = true,
                ':' | '-' if next.is_whitespace() && (c == ':' || value_start) => {
                    value_start = true;
                }
                _ if c.is_whitespace() => {}
                _ => value_start = false,
            }
            prev = c;
        }
    }
    if let Some((q, l, k)) = quote {
        return Some(format!(
            "line {l}, column {k}: the quoted value started by {q:?} is never closed"
        ));
    }
    open.last()
        .map(|&(o, l, k)| format!("line {l}, column {k}: the {o:?} here is never closed"))
}

/// Scans the used fields out of `metadata.yaml`'s text (see the module docs).
pub(crate) fn parse_metadata(text: &str) -> Metadata {
    let mut m = Metadata::default();
    // The indentation of `relative_file_paths:` while its block list is being read.
    let mut paths_indent: Option<usize> = None;
    for line in text.lines() {
        let indent = line.len() - line.trim_start().len();
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        if let Some(key_indent) = paths_indent {
            if let Some(item) = t.strip_prefix("- ").or_else(|| (t == "-").then_some(""))
                && indent >= key_indent
            {
                m.relative_file_paths.push(scalar(item));
                continue;
            }
            paths_indent = None;
        }
        let entry = t.strip_prefix("- ").unwrap_or(t);
        let Some((key, value)) = entry.split_once(':') else {
            continue;
        };
        let value = value.trim();
        match key.trim() {
            "storage_identifier" => m.storage_identifier = Some(scalar(value)),
            "compression_format" => m.compression_format = Some(scalar(value)),
            "compression_mode" => m.compression_mode = Some(scalar(value)),
            "relative_file_paths" => {
                if let Some(list) = value.strip_prefix('[').and_then(|v| v.strip_suffix(']')) {
                    m.relative_file_paths
                        .extend(list.split(',').map(scalar).filter(|s| !s.is_empty()));
                } else {
                    paths_indent = Some(indent);
                }
            }
            "topic_metadata" => m.topics.push(MetaTopic::default()),
            "name" | "type" | "serialization_format" => {
                if let Some(topic) = m.topics.last_mut() {
                    let v = scalar(value);
                    match key.trim() {
                        "name" => topic.name = v,
                        "type" => topic.type_name = v,
                        _ => topic.serialization_format = v,
                    }
                }
            }
            _ => {}
        }
    }
    m
}

/// A bag resolved to its storage files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct BagFiles {
    pub(crate) storage: Storage,
    /// The storage files, in the bag's order.
    pub(crate) files: Vec<PathBuf>,
    /// The metadata, when the bag has a `metadata.yaml`.
    pub(crate) metadata: Option<Metadata>,
    /// The metadata file, when there is one.
    pub(crate) metadata_path: Option<PathBuf>,
}

/// The trailing number of a split bag's file (`run_12.db3` is 12), for ordering.
fn split_index(p: &Path) -> (u64, String) {
    let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or_default();
    let digits: String = stem
        .chars()
        .rev()
        .take_while(char::is_ascii_digit)
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect();
    (digits.parse().unwrap_or(0), stem.to_owned())
}

fn storage_error(path: &Path, message: String) -> Error {
    Error::BagStorage {
        message,
        path: path.to_path_buf(),
    }
}

/// Resolves a bag directory, a `metadata.yaml`, or a storage file next to one. Returns `None`
/// for a path that is none of these (an ordinary file without a `metadata.yaml` beside it is
/// left to the other readers).
///
/// Errors: the metadata cannot be read, names another storage, a compressed bag, or files
/// that are not there; a directory without metadata or storage files.
pub(crate) fn resolve(path: &Path) -> Result<Option<BagFiles>> {
    let is_metadata = path.file_name().is_some_and(|n| n == METADATA_FILE);
    let dir = if path.is_dir() {
        path.to_path_buf()
    } else if is_metadata {
        path.parent().map(Path::to_path_buf).unwrap_or_default()
    } else {
        let ext = path.extension().and_then(|e| e.to_str());
        let storage = match ext {
            Some("db3") => Storage::Sqlite3,
            Some("mcap") => Storage::Mcap,
            _ => return Ok(None),
        };
        // A single storage file: checked against the metadata beside it, when there is one.
        let meta_path = path.parent().map(|d| d.join(METADATA_FILE));
        let (metadata, metadata_path) = match meta_path.filter(|p| p.is_file()) {
            Some(mp) => {
                let m = read_metadata(&mp)?;
                // Metadata that does not list the file is about another bag: the file is
                // read on its own.
                if lists(&m, path) {
                    (Some(m), Some(mp))
                } else {
                    (None, None)
                }
            }
            None => (None, None),
        };
        let bag = BagFiles {
            storage,
            files: vec![path.to_path_buf()],
            metadata,
            metadata_path,
        };
        check_metadata(&bag)?;
        return Ok(Some(bag));
    };
    let meta_path = dir.join(METADATA_FILE);
    if meta_path.is_file() {
        let metadata = read_metadata(&meta_path)?;
        let storage = match metadata.storage_identifier.as_deref() {
            Some("sqlite3") => Storage::Sqlite3,
            Some("mcap") => Storage::Mcap,
            Some(other) => {
                return Err(storage_error(
                    &meta_path,
                    format!(
                        "storage_identifier is {other:?}: only the \"sqlite3\" and \"mcap\" \
                         storages are read"
                    ),
                ));
            }
            None => {
                return Err(storage_error(
                    &meta_path,
                    "no storage_identifier: not a rosbag2 metadata file".to_owned(),
                ));
            }
        };
        if metadata.relative_file_paths.is_empty() {
            return Err(storage_error(
                &meta_path,
                "relative_file_paths lists no storage file".to_owned(),
            ));
        }
        let files = metadata
            .relative_file_paths
            .iter()
            .map(|f| dir.join(f))
            .collect();
        let bag = BagFiles {
            storage,
            files,
            metadata: Some(metadata),
            metadata_path: Some(meta_path),
        };
        check_metadata(&bag)?;
        return Ok(Some(bag));
    }
    if is_metadata {
        return Err(Error::Io {
            action: "opening",
            source: std::io::Error::from(std::io::ErrorKind::NotFound),
            path: path.to_path_buf(),
        });
    }
    // A directory without metadata: its storage files, in split order.
    let entries = std::fs::read_dir(&dir).map_err(|source| Error::Io {
        action: "listing",
        source,
        path: dir.clone(),
    })?;
    let mut db3 = Vec::new();
    let mut mcap = Vec::new();
    for e in entries.flatten() {
        let p = e.path();
        match p.extension().and_then(|x| x.to_str()) {
            Some("db3") => db3.push(p),
            Some("mcap") => mcap.push(p),
            _ => {}
        }
    }
    let (storage, mut files) = match (db3.is_empty(), mcap.is_empty()) {
        (false, true) => (Storage::Sqlite3, db3),
        (true, false) => (Storage::Mcap, mcap),
        (true, true) => {
            return Err(storage_error(
                &dir,
                format!("a directory without {METADATA_FILE}, .db3 or .mcap files: not a bag"),
            ));
        }
        (false, false) => {
            return Err(storage_error(
                &dir,
                format!("both .db3 and .mcap files and no {METADATA_FILE}: give the storage file"),
            ));
        }
    };
    files.sort_by_key(|p| split_index(p));
    Ok(Some(BagFiles {
        storage,
        files,
        metadata: None,
        metadata_path: None,
    }))
}

/// Whether the metadata lists `file` (by file name) among its storage files.
fn lists(m: &Metadata, file: &Path) -> bool {
    let name = file.file_name();
    m.relative_file_paths
        .iter()
        .any(|f| Path::new(f).file_name() == name)
}

/// Errors: the file cannot be read, or it has no `storage_identifier` and a YAML syntax error
/// explains why (see [`yaml_syntax_error`]; the scanner is not a full YAML parser, so it only
/// explains a file the fields could not be read from, and never refuses one they could).
fn read_metadata(path: &Path) -> Result<Metadata> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        action: "reading",
        source,
        path: path.to_path_buf(),
    })?;
    let metadata = parse_metadata(&text);
    if metadata.storage_identifier.is_none()
        && let Some(e) = yaml_syntax_error(&text)
    {
        return Err(storage_error(path, format!("not valid YAML: {e}")));
    }
    Ok(metadata)
}

/// The checks that need only the metadata: the storage it names, compression, the files.
fn check_metadata(bag: &BagFiles) -> Result<()> {
    let (Some(m), Some(mp)) = (&bag.metadata, &bag.metadata_path) else {
        return Ok(());
    };
    let named = match bag.storage {
        Storage::Sqlite3 => "sqlite3",
        Storage::Mcap => "mcap",
    };
    if let Some(id) = &m.storage_identifier
        && id != named
    {
        return Err(storage_error(
            mp,
            format!(
                "storage_identifier is {id:?}, but {} is a {named} file",
                bag.files
                    .first()
                    .map(|f| f.display().to_string())
                    .unwrap_or_default()
            ),
        ));
    }
    let set = |v: &Option<String>| v.as_deref().is_some_and(|s| !s.is_empty() && s != "none");
    if set(&m.compression_format) || set(&m.compression_mode) {
        return Err(storage_error(
            mp,
            format!(
                "a compressed bag (compression_mode {:?}, compression_format {:?}) is not read: \
                 convert it uncompressed first (ros2 bag convert -i BAG -o out.yaml, with out.yaml naming no compression; or rosbags-convert)",
                m.compression_mode.as_deref().unwrap_or_default(),
                m.compression_format.as_deref().unwrap_or_default()
            ),
        ));
    }
    for f in &bag.files {
        if !f.is_file() {
            return Err(storage_error(
                mp,
                format!(
                    "relative_file_paths lists {}, which is not there",
                    f.display()
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;

    #[test]
    fn metadata_of_both_writers_is_scanned() {
        // yaml-cpp order (rosbag2), with a quoted QoS block and a flow list.
        let rosbag2 = "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: sqlite3\n  \
            duration:\n    nanoseconds: 10\n  topics_with_message_count:\n    - topic_metadata:\n        \
            name: /scan\n        type: sensor_msgs/msg/LaserScan\n        serialization_format: cdr\n        \
            offered_qos_profiles: \"- history: 3\\n  depth: 0\"\n      message_count: 6\n  \
            compression_format: \"\"\n  compression_mode: \"\"\n  relative_file_paths:\n    - run_0.db3\n    \
            - run_1.db3\n  files:\n    - path: run_0.db3\n";
        assert_eq!(yaml_syntax_error(rosbag2), None);
        let m = parse_metadata(rosbag2);
        assert_eq!(m.storage_identifier.as_deref(), Some("sqlite3"));
        assert_eq!(m.relative_file_paths, ["run_0.db3", "run_1.db3"]);
        assert_eq!(
            (
                m.compression_format.as_deref(),
                m.compression_mode.as_deref()
            ),
            (Some(""), Some(""))
        );
        assert_eq!(
            m.topics,
            [MetaTopic {
                name: "/scan".into(),
                type_name: "sensor_msgs/msg/LaserScan".into(),
                serialization_format: "cdr".into()
            }]
        );
        let flow = parse_metadata(
            "storage_identifier: 'mcap'\nrelative_file_paths: [a.mcap, \"b.mcap\"]\n",
        );
        assert_eq!(flow.storage_identifier.as_deref(), Some("mcap"));
        assert_eq!(flow.relative_file_paths, ["a.mcap", "b.mcap"]);
    }

    #[test]
    fn yaml_syntax_errors_are_placed() {
        assert_eq!(
            yaml_syntax_error("version: 5\ngarbage: [\n").as_deref(),
            Some("line 2, column 10: the '[' here is never closed")
        );
        assert!(
            yaml_syntax_error("a: \"open\n")
                .unwrap()
                .starts_with("line 1, column 4")
        );
        assert!(
            yaml_syntax_error("a: [b}\n")
                .unwrap()
                .contains("closes the '['")
        );
        assert!(
            yaml_syntax_error("a: ]\n")
                .unwrap()
                .contains("closes nothing")
        );
        assert!(yaml_syntax_error("a:\n\tb: 1\n").unwrap().contains("tab"));
        // Valid YAML: brackets and quotes inside plain scalars, comments, escapes.
        for ok in [
            "name: robot's [arm]\n",
            "a: 'it''s'\nb: \"x\\\" [\"\n",
            "a: 1 # [ not closed\n",
            "l: [a, [b, c], {d: e}]\n",
            "k: -x\n- [a]\n",
        ] {
            assert_eq!(yaml_syntax_error(ok), None, "{ok}");
        }
    }

    #[test]
    fn split_files_sort_by_number() {
        let mut v = ["b_10.db3", "b_2.db3", "b_0.db3"]
            .map(PathBuf::from)
            .to_vec();
        v.sort_by_key(|p| split_index(p));
        assert_eq!(v, ["b_0.db3", "b_2.db3", "b_10.db3"].map(PathBuf::from));
    }
}
