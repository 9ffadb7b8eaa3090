//! The map file: an [`ObjectMap`] (its whole store, bandwidth choice and accuracy) in a
//! versioned, checksummed little-endian binary file that survives crashes.
//!
//! # Layout, version 2
//!
//! Every number is little-endian; offsets are bytes from the start of the file; `n` is the
//! number of stored observations.
//!
//! | offset | size | type | field |
//! | ---: | ---: | --- | --- |
//! | 0 | 8 | `u8[8]` | magic `b"GROVEMAP"` |
//! | 8 | 4 | `u32` | format version, 2 |
//! | 12 | 4 | `u32` | flags: bit 0 the quota is bounded, bit 1 the origin is known, bit 2 the time origin is known; other bits 0 |
//! | 16 | 8 | `u64` | quota `C` (0 when unbounded) |
//! | 24 | 1 | `u8` | policy: 0 equal probability, 1 naive recursive, 2 half-life |
//! | 25 | 1 | `u8` | bandwidth: 0 fixed (`hx`, `hy` below), 1 Scott's rule, 2 Silverman's rule |
//! | 26 | 6 | | zero |
//! | 32 | 8 | `f64` | `alpha` (0 under the naive policy; the half-life in seconds under policy 2) |
//! | 40 | 8 | `f64` | cell size of the spatial index, m |
//! | 48 | 16 | `f64[2]` | origin `x, y` of the local frame, world frame, m (0 when unknown) |
//! | 64 | 8 | `f64` | time origin, s (0 when unknown) |
//! | 72 | 8 | `f64` | acceptance probability `p` |
//! | 80 | 8 | `u64` | valid observations offered |
//! | 88 | 8 | `u64` | observations rejected as invalid |
//! | 96 | 8 | `u64` | sampling periods |
//! | 104 | 8 | `u64` | seed |
//! | 112 | 32 | `u64[4]` | random generator state (xoshiro256++) |
//! | 144 | 32 | `f64[4]` | running sums `x, y, x^2, y^2` of the local coordinates |
//! | 176 | 16 | `f64[2]` | fixed bandwidth `hx, hy`, m (0 for a rule) |
//! | 192 | 8 | `f64` | truncation accuracy `eps` |
//! | 200 | 8 | `u64` | `n` |
//! | 208 | `8n` | `i64[n]` | `x`, quanta of `cell / 65536` from the origin |
//! | `208 + 8n` | `8n` | `i64[n]` | `y`, quanta of `cell / 65536` from the origin |
//! | `208 + 16n` | `4n` | `f32[n]` | `t`, s from the time origin |
//! | `208 + 20n` | `2n` | `u16[n]` | tag |
//! | `208 + 22n` | | | sections, until the checksum (version 2 knows five: `KEYS`, the half-life policy's key per observation, required under that policy; and, optional, `grov`, the grove; `clsf`, the classifier's delta and tag (added within version 2; older files lack it); `grid`, the default reconstruction grid; `look`, the store of looks of observation effort) |
//! | end - 4 | 4 | `u32` | CRC-32 (IEEE, as `zlib.crc32`) of every byte before it |
//!
//! The observations are in the store's deterministic order. Positions are the integer quanta
//! the store holds (`grovemap::StoreSnapshot::x_q`), so a saved store continues exactly;
//! world coordinates are `origin + ((x + 1/2) q, (y + 1/2) q)` with `q = cell / 65536`
//! (computed in `f64`; the centre of the quantum). A section is a 4-byte ASCII tag, a `u64` length `L`
//! and `L` bytes; a tag whose first byte is a lowercase letter is optional (a reader that does
//! not know it skips it), any other tag is required (a reader that does not know it refuses
//! the file). A later format adds data (a grove model, say) as new sections; a change to the
//! fixed part takes a new version number. Every version ends with the CRC-32 of what precedes
//! it.
//!
//! The half-life policy (id 2) keeps one `f64` forgetting key per observation (see
//! `grovemap::Policy::HalfLife`): they are the required section `KEYS`, `8n` bytes, `f64[n]`
//! in the columns' order, present exactly when the policy is 2 (added within version 1: a
//! reader that predates the half-life policy refuses a policy-2 file at the policy byte, and
//! would refuse the unknown required section). A policy id this build does not know is
//! refused with [`Error::UnknownMapPolicy`].
//!
//! Version 1 stored `x`, `y` as `f32` metres from the origin (`208 + 14n` bytes of columns,
//! in a map's store and in its looks section's); version 2 stores the quanta, which
//! round-trip exactly. A version-1 file still loads: its positions are quantised on reading
//! (the quantum holding each, as the store quantises what it is given, so a point moves by
//! at most half a quantum); everything else reads as written, and saving writes version 2.
//!
//! Reading the columns with numpy, without grovemap:
//!
//! ```text
//! import numpy as np, zlib
//! b = open("map.grovemap", "rb").read()
//! assert b[:8] == b"GROVEMAP" and zlib.crc32(b[:-4]) == int.from_bytes(b[-4:], "little")
//! n = int.from_bytes(b[200:208], "little")
//! xq, yq = (np.frombuffer(b, "<i8", n, 208 + 8 * n * k) for k in range(2))
//! t = np.frombuffer(b, "<f4", n, 208 + 16 * n)
//! tag = np.frombuffer(b, "<u2", n, 208 + 20 * n)
//! (cell,) = np.frombuffer(b, "<f8", 1, 40)
//! ox, oy = np.frombuffer(b, "<f8", 2, 48)
//! world_x, world_y = ox + (xq + 0.5) * (cell / 65536), oy + (yq + 0.5) * (cell / 65536)
//! ```

use std::io::Write as _;
use std::path::Path;

use grovemap::effort::{LookConfig, LookSampler, Looks};
use grovemap::kde::GridSpec;
use grovemap::{
    Accuracy, Bandwidth, BandwidthChoice, BandwidthRule, Grove, GroveLayout, NearestTree as _,
    ObjectClassifier, ObjectMap, ObservationStore, Point2, Policy, Quota, RegularGrove,
    StoreSnapshot, Tag, TreeId, TreeList, Vector2,
};

use crate::error::{Error, Result};

/// The first eight bytes of every map file.
pub const MAP_MAGIC: [u8; 8] = *b"GROVEMAP";

/// The newest map format version this build writes and reads.
pub const MAP_FORMAT_VERSION: u32 = 2;

/// Bytes before the columns.
const HEADER_LEN: usize = 208;
/// Bytes of one observation over the four columns.
const RECORD_LEN: usize = 22;
/// The same in version 1 (`f32` x, y, t and `u16` tag).
const RECORD_LEN_V1: usize = 14;
/// The smallest file: the header and the checksum.
const MIN_LEN: usize = HEADER_LEN + 4;

const FLAG_BOUNDED: u32 = 1;
const FLAG_ORIGIN: u32 = 2;
const FLAG_TIME_ORIGIN: u32 = 4;

/// Writes `map` to `path` atomically (see [`crate::write_atomic`]): a crash mid-save leaves
/// the previous file intact. The layout is described in the module documentation.
///
/// ```
/// use grovemap::{BandwidthChoice, BandwidthRule, ObjectMap, Observation, ObservationStore};
/// let dir = std::env::temp_dir().join(format!("grovemap-doc-map-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let path = dir.join("map.grovemap");
/// let mut map = ObjectMap::new(
///     ObservationStore::builder().quota(100).seed(1).build()?,
///     BandwidthChoice::Rule(BandwidthRule::Scott),
/// );
/// map.insert_batch(&[Observation::new(1.0, 2.0, 0.0), Observation::new(3.0, 1.0, 0.5)]);
/// grovemap_io::save_map(&path, &map)?;
/// let back = grovemap_io::load_map(&path)?;
/// assert_eq!(back.store().snapshot(), map.store().snapshot());
/// # std::fs::remove_dir_all(&dir).unwrap();
/// # Ok::<(), grovemap_io::Error>(())
/// ```
pub fn save_map(path: &Path, map: &ObjectMap) -> Result<()> {
    let bytes = encode_map(map);
    crate::write_atomic(path, |w| w.write_all(&bytes))
}

/// Reads a map file written by [`save_map`].
///
/// Errors, never a wrong map: the file cannot be read; it is not a map file (wrong magic);
/// it was written by a newer format version; it is truncated (the error says how many bytes
/// were expected and found); its checksum does not match; its contents are inconsistent
/// (a value out of range, an unknown required section).
pub fn load_map(path: &Path) -> Result<ObjectMap> {
    load_map_and_skipped(path).map(|(map, _)| map)
}

/// [`load_map`], and the tags of the optional sections the file holds that this build does
/// not know (a newer grovemap's additions) and skipped: [`save_map`] of the map would not
/// write them again, so a caller that replaces the file (an append) should refuse or warn.
///
/// Errors: as [`load_map`].
pub fn load_map_and_skipped(path: &Path) -> Result<(ObjectMap, Vec<String>)> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        action: "reading",
        source,
        path: path.to_path_buf(),
    })?;
    decode(&bytes, path)
}

/// The bytes of the map file of `map` (what [`save_map`] writes).
pub fn encode_map(map: &ObjectMap) -> Vec<u8> {
    let s = map.store().snapshot();
    let mut b = Vec::with_capacity(MIN_LEN + RECORD_LEN * s.len());
    let (kind, hx, hy) = match map.bandwidth_choice() {
        BandwidthChoice::Fixed(h) => (0u8, h.hx(), h.hy()),
        BandwidthChoice::Rule(BandwidthRule::Scott) => (1u8, 0.0, 0.0),
        BandwidthChoice::Rule(BandwidthRule::Silverman) => (2u8, 0.0, 0.0),
    };
    encode_store_into(&mut b, &s, (kind, hx, hy, map.accuracy().eps()));
    if let Some(grove) = map.grove() {
        let payload = encode_grove(grove);
        b.extend_from_slice(GROVE_TAG);
        b.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        b.extend_from_slice(&payload);
    }
    if let Some(classifier) = map.classifier() {
        let payload = encode_classifier(&classifier);
        b.extend_from_slice(CLASSIFIER_TAG);
        b.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        b.extend_from_slice(&payload);
    }
    if let Some(grid) = map.grid() {
        let payload = encode_grid(grid);
        b.extend_from_slice(GRID_TAG);
        b.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        b.extend_from_slice(&payload);
    }
    if let Some(looks) = map.looks() {
        let payload = encode_looks(looks);
        b.extend_from_slice(LOOKS_TAG);
        b.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        b.extend_from_slice(&payload);
    }
    let crc = crc32fast::hash(&b);
    b.extend_from_slice(&crc.to_le_bytes());
    b
}

/// Writes a store's header and columns, bytes `0 .. 208 + 22 n` of a map file, with the
/// bandwidth kind, `hx`, `hy` and accuracy `eps` given.
fn encode_store_into(b: &mut Vec<u8>, s: &StoreSnapshot, (kind, hx, hy, eps): (u8, f64, f64, f64)) {
    let n = s.len();
    let start = b.len();
    b.extend_from_slice(&MAP_MAGIC);
    b.extend_from_slice(&MAP_FORMAT_VERSION.to_le_bytes());
    let mut flags = 0;
    if s.quota != Quota::Unbounded {
        flags |= FLAG_BOUNDED;
    }
    if s.origin.is_some() {
        flags |= FLAG_ORIGIN;
    }
    if s.time_origin_s.is_some() {
        flags |= FLAG_TIME_ORIGIN;
    }
    b.extend_from_slice(&flags.to_le_bytes());
    b.extend_from_slice(&(s.quota.limit().unwrap_or(0) as u64).to_le_bytes());
    let (policy, alpha) = match s.policy {
        Policy::EqualProbability { alpha } => (0u8, alpha),
        Policy::NaiveRecursive => (1u8, 0.0),
        Policy::HalfLife { half_life_s } => (POLICY_HALF_LIFE, half_life_s),
    };
    b.push(policy);
    b.push(kind);
    b.extend_from_slice(&[0u8; 6]);
    let origin = s.origin.unwrap_or(Point2::origin());
    for v in [
        alpha,
        s.cell_m,
        origin.x,
        origin.y,
        s.time_origin_s.unwrap_or(0.0),
        s.p,
    ] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for v in [s.offered, s.rejected_invalid, s.periods, s.seed] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for v in s.rng_state {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for v in s.moment_sums {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for v in [hx, hy, eps] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b.extend_from_slice(&(n as u64).to_le_bytes());
    debug_assert_eq!(b.len() - start, HEADER_LEN);
    for col in [&s.x_q, &s.y_q] {
        for v in col {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    for v in &s.t_s {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for v in &s.tag {
        b.extend_from_slice(&v.to_le_bytes());
    }
    if policy == POLICY_HALF_LIFE {
        b.extend_from_slice(KEYS_TAG);
        b.extend_from_slice(&(8 * s.key.len() as u64).to_le_bytes());
        for v in &s.key {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
}

/// Little-endian reads at fixed offsets of a buffer whose length the caller has checked.
struct Le<'a>(&'a [u8]);

impl Le<'_> {
    fn bytes<const N: usize>(&self, at: usize) -> [u8; N] {
        let mut a = [0u8; N];
        a.copy_from_slice(&self.0[at..at + N]);
        a
    }
    fn u32(&self, at: usize) -> u32 {
        u32::from_le_bytes(self.bytes(at))
    }
    fn u64(&self, at: usize) -> u64 {
        u64::from_le_bytes(self.bytes(at))
    }
    fn f64(&self, at: usize) -> f64 {
        f64::from_le_bytes(self.bytes(at))
    }
}

/// Decodes the bytes of a map file (see [`load_map`] for the errors); `path` only names the
/// source in errors.
pub fn decode_map(bytes: &[u8], path: &Path) -> Result<ObjectMap> {
    decode(bytes, path).map(|(map, _)| map)
}

/// [`decode_map`], and the tags of the optional sections it skipped.
fn decode(bytes: &[u8], path: &Path) -> Result<(ObjectMap, Vec<String>)> {
    let found = bytes.len() as u64;
    let truncated = |expected: u64| Error::TruncatedMap {
        expected,
        found,
        path: path.to_path_buf(),
    };
    let invalid = |message: String| Error::InvalidMap {
        message,
        path: path.to_path_buf(),
    };
    if bytes.len() < MAP_MAGIC.len() {
        return Err(if MAP_MAGIC.starts_with(bytes) {
            truncated(MIN_LEN as u64)
        } else {
            Error::NotAMapFile {
                path: path.to_path_buf(),
            }
        });
    }
    if bytes[..MAP_MAGIC.len()] != MAP_MAGIC {
        return Err(Error::NotAMapFile {
            path: path.to_path_buf(),
        });
    }
    if bytes.len() < 16 {
        return Err(truncated(MIN_LEN as u64));
    }
    let le = Le(bytes);
    let version = le.u32(8);
    let body = &bytes[..bytes.len() - 4];
    let stored = le.u32(bytes.len() - 4);
    let computed = crc32fast::hash(body);
    let checksum = || Error::MapChecksum {
        stored,
        computed,
        path: path.to_path_buf(),
    };
    if version != MAP_FORMAT_VERSION {
        // Every version ends with the CRC, so a damaged version field is told apart from a
        // genuinely newer file.
        if stored != computed {
            return Err(checksum());
        }
        if version > MAP_FORMAT_VERSION {
            return Err(Error::NewerMapFormat {
                version,
                supported: MAP_FORMAT_VERSION,
                path: path.to_path_buf(),
            });
        }
        if version != 1 {
            return Err(invalid(format!("format version {version} does not exist")));
        }
    }
    let rec_len = record_len(version);
    if bytes.len() < MIN_LEN {
        return Err(truncated(MIN_LEN as u64));
    }
    let n64 = le.u64(200);
    let expected = n64
        .checked_mul(rec_len as u64)
        .and_then(|c| c.checked_add(MIN_LEN as u64))
        .unwrap_or(u64::MAX);
    if stored != computed {
        return Err(match claimed_len(bytes, expected) {
            Some(Claimed::Length(claimed)) if claimed > found => truncated(claimed),
            Some(Claimed::Trailing(end)) => invalid(format!(
                "{} bytes follow the end of the map (its checksum matches at byte {end}): \
                 something was appended to the file; the map before them is intact (truncate \
                 the file to {end} bytes to read it)",
                found - end
            )),
            _ => checksum(),
        });
    }
    if expected > found {
        return Err(invalid(format!(
            "{n64} observations need {expected} bytes, the file has {found}"
        )));
    }
    let n = n64 as usize; // fits: 22 n <= the file's length
    let id = bytes[24];
    if id > POLICY_HALF_LIFE {
        return Err(Error::UnknownMapPolicy {
            id,
            path: path.to_path_buf(),
        });
    }
    let mut snapshot = header_and_columns(&le, n, version).map_err(invalid)?;
    let mut found_sections =
        sections(&bytes[HEADER_LEN + rec_len * n..body.len()]).map_err(|e| match e {
            SectionError::Unknown(tag) => Error::UnknownMapSection {
                tag,
                path: path.to_path_buf(),
            },
            SectionError::Malformed(m) => invalid(m),
        })?;
    match (id == POLICY_HALF_LIFE, found_sections.keys.take()) {
        (true, Some(k)) if k.len() == n => snapshot.key = k,
        (true, Some(k)) => {
            return Err(invalid(format!(
                "section \"KEYS\" holds {} keys for {n} observations",
                k.len()
            )));
        }
        (true, None) => {
            return Err(invalid(
                "half-life policy without its section \"KEYS\"".to_owned(),
            ));
        }
        (false, Some(_)) => {
            return Err(invalid(format!(
                "section \"KEYS\" under policy {id}, which keeps no keys"
            )));
        }
        (false, None) => {}
    }
    let kind = bytes[25];
    let (hx, hy) = (le.f64(176), le.f64(184));
    let bandwidth = match kind {
        0 => BandwidthChoice::Fixed(
            Bandwidth::new(hx, hy).map_err(|e| invalid(format!("fixed bandwidth: {e}")))?,
        ),
        1 | 2 if hx == 0.0 && hy == 0.0 => BandwidthChoice::Rule(if kind == 1 {
            BandwidthRule::Scott
        } else {
            BandwidthRule::Silverman
        }),
        1 | 2 => {
            return Err(invalid(format!(
                "bandwidth rule {kind} with hx = {hx}, hy = {hy} (expected 0)"
            )));
        }
        k => {
            return Err(invalid(format!(
                "bandwidth kind at offset 25 is {k}, expected 0, 1 or 2"
            )));
        }
    };
    let accuracy = Accuracy::relative_to_peak(le.f64(192))
        .map_err(|e| invalid(format!("accuracy at offset 192: {e}")))?;
    let store = ObservationStore::from_snapshot(&snapshot).map_err(|e| invalid(e.to_string()))?;
    let mut map = ObjectMap::new(store, bandwidth).with_accuracy(accuracy);
    map.set_grove(found_sections.grove);
    map.set_classifier(found_sections.classifier);
    map.set_grid(found_sections.grid);
    map.set_looks(found_sections.looks);
    Ok((map, found_sections.skipped))
}

/// The length a file whose columns end at `columns_end - 4` claims, walking its section
/// headers (untrusted: only used to tell a cut file from a damaged one once the checksum has
/// failed), or where a whole map ends before the file does (bytes appended to it: the CRC of
/// what comes before a section boundary matches the 4 bytes there). `None` when a section
/// header is implausible (it is then a damaged file).
fn claimed_len(bytes: &[u8], columns_end: u64) -> Option<Claimed> {
    let found = bytes.len() as u64;
    // Where the next section starts; a file ends with the 4 bytes of its CRC.
    let mut at = columns_end.checked_sub(4)?;
    // The CRC of the bytes before `at`, carried from boundary to boundary.
    let (mut crc, mut hashed) = (crc32fast::Hasher::new(), 0usize);
    loop {
        let end = at.checked_add(4)?;
        if end >= found {
            // Walked exactly to the CRC (a damaged file), or something claims bytes beyond
            // the end (a cut one).
            return Some(Claimed::Length(end));
        }
        let i = at as usize; // < found - 4
        crc.update(&bytes[hashed..i]);
        hashed = i;
        if crc.clone().finalize() == Le(bytes).u32(i) {
            return Some(Claimed::Trailing(end));
        }
        if found - end < 12 {
            return Some(Claimed::Length(end + 12)); // cut inside a section header
        }
        if !bytes[i..i + 4].iter().all(u8::is_ascii_alphanumeric) {
            return None;
        }
        let mut len = [0u8; 8];
        len.copy_from_slice(&bytes[i + 4..i + 12]);
        at = at.checked_add(12)?.checked_add(u64::from_le_bytes(len))?;
    }
}

/// What a damaged file's section headers say of its length (see [`claimed_len`]).
enum Claimed {
    /// The file should have this many bytes.
    Length(u64),
    /// A whole map ends at this byte, before the end of the file.
    Trailing(u64),
}

/// The store snapshot of a file whose length covers `n` records (checked).
/// Bytes of one observation over the four columns of format `version` (1 or 2).
fn record_len(version: u32) -> usize {
    if version == 1 {
        RECORD_LEN_V1
    } else {
        RECORD_LEN
    }
}

fn header_and_columns(
    le: &Le<'_>,
    n: usize,
    version: u32,
) -> std::result::Result<StoreSnapshot, String> {
    let flags = le.u32(12);
    if flags & !(FLAG_BOUNDED | FLAG_ORIGIN | FLAG_TIME_ORIGIN) != 0 {
        return Err(format!("unknown flags {flags:#x} at offset 12"));
    }
    if le.0[26..32].iter().any(|&b| b != 0) {
        return Err("reserved bytes 26..32 are not zero".to_owned());
    }
    let quota_raw = le.u64(16);
    let quota = if flags & FLAG_BOUNDED != 0 {
        Quota::Bounded(
            usize::try_from(quota_raw).map_err(|_| format!("quota {quota_raw} is too large"))?,
        )
    } else if quota_raw == 0 {
        Quota::Unbounded
    } else {
        return Err(format!("unbounded store with quota {quota_raw}"));
    };
    let alpha = le.f64(32);
    let policy = match le.0[24] {
        0 => Policy::EqualProbability { alpha },
        1 if alpha == 0.0 => Policy::NaiveRecursive,
        1 => return Err(format!("naive policy with alpha = {alpha} (expected 0)")),
        POLICY_HALF_LIFE => Policy::HalfLife { half_life_s: alpha },
        k => return Err(format!("policy at offset 24 is {k}, expected 0, 1 or 2")),
    };
    let known = |flag: u32, what: &str, v: &[f64]| {
        if flags & flag != 0 {
            Ok(true)
        } else if v.iter().all(|&x| x == 0.0) {
            Ok(false)
        } else {
            Err(format!("{what} is not marked known but is not zero"))
        }
    };
    let (ox, oy, t0) = (le.f64(48), le.f64(56), le.f64(64));
    let origin = known(FLAG_ORIGIN, "origin", &[ox, oy])?.then(|| Point2::new(ox, oy));
    let time_origin_s = known(FLAG_TIME_ORIGIN, "time origin", &[t0])?.then_some(t0);
    if !t0.is_finite() {
        return Err(format!("the time origin at offset 64 is {t0}, not finite"));
    }
    let f32s = |at: usize| -> Vec<f32> {
        le.0[at..at + 4 * n]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    };
    let i64s = |at: usize| -> Vec<i64> {
        le.0[at..at + 8 * n]
            .chunks_exact(8)
            .map(|c| i64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect()
    };
    let col = HEADER_LEN;
    // Version 1: f32 metres from the origin, quantised afterwards by the store's own rule
    // (`StoreSnapshot::quantum_index`), so a point moves by at most half a quantum.
    let (x_q, y_q, t_at, tag_at) = if version == 1 {
        (Vec::new(), Vec::new(), col + 8 * n, col + 12 * n)
    } else {
        (i64s(col), i64s(col + 8 * n), col + 16 * n, col + 20 * n)
    };
    let mut snapshot = StoreSnapshot {
        quota,
        policy,
        cell_m: le.f64(40),
        origin,
        time_origin_s,
        p: le.f64(72),
        offered: le.u64(80),
        rejected_invalid: le.u64(88),
        periods: le.u64(96),
        seed: le.u64(104),
        rng_state: [le.u64(112), le.u64(120), le.u64(128), le.u64(136)],
        moment_sums: [le.f64(144), le.f64(152), le.f64(160), le.f64(168)],
        x_q,
        y_q,
        t_s: f32s(t_at),
        tag: le.0[tag_at..tag_at + 2 * n]
            .chunks_exact(2)
            .map(|c| u16::from_le_bytes([c[0], c[1]]))
            .collect(),
        key: Vec::new(),
    };
    // No reader gives a time the store cannot hold; an infinite one is damage.
    if let Some(i) = snapshot.t_s.iter().position(|t| !t.is_finite()) {
        return Err(format!(
            "record {i} has the time {} s, not finite",
            snapshot.t_s[i]
        ));
    }
    if version == 1 {
        let metres = |at: usize| f32s(at).into_iter().map(f64::from);
        let (xs, ys): (Vec<f64>, Vec<f64>) = (metres(col).collect(), metres(col + 4 * n).collect());
        // A non-finite f32 would quantise to a finite offset: refuse it, as version 1 did.
        if let Some(v) = xs.iter().chain(&ys).find(|v| !v.is_finite()) {
            return Err(format!("a version-1 position of {v} m is not finite"));
        }
        snapshot.x_q = xs.iter().map(|&v| snapshot.quantum_index(v)).collect();
        snapshot.y_q = ys.iter().map(|&v| snapshot.quantum_index(v)).collect();
    }
    Ok(snapshot)
}

enum SectionError {
    Unknown(String),
    Malformed(String),
}

/// The sections a file holds.
#[derive(Default)]
struct Sections {
    grove: Option<Grove>,
    classifier: Option<ObjectClassifier>,
    grid: Option<GridSpec>,
    looks: Option<Looks>,
    keys: Option<Vec<f64>>,
    /// The tags of the optional sections this build does not know, skipped.
    skipped: Vec<String>,
}

/// Walks the sections after the columns: reads the grove, grid, looks and key sections, skips
/// other optional ones and refuses unknown required ones.
fn sections(mut rest: &[u8]) -> std::result::Result<Sections, SectionError> {
    let mut out = Sections::default();
    while !rest.is_empty() {
        if rest.len() < 12 {
            return Err(SectionError::Malformed(format!(
                "{} stray bytes after the columns (a section header needs 12)",
                rest.len()
            )));
        }
        let tag = &rest[..4];
        let mut len = [0u8; 8];
        len.copy_from_slice(&rest[4..12]);
        let len = u64::from_le_bytes(len);
        let name = String::from_utf8_lossy(tag).into_owned();
        if len > (rest.len() - 12) as u64 {
            return Err(SectionError::Malformed(format!(
                "section {name:?} claims {len} bytes, {} remain",
                rest.len() - 12
            )));
        }
        let payload = &rest[12..12 + len as usize];
        if tag == GROVE_TAG {
            out.grove = Some(decode_grove(payload).map_err(SectionError::Malformed)?);
        } else if tag == CLASSIFIER_TAG {
            out.classifier = Some(decode_classifier(payload).map_err(SectionError::Malformed)?);
        } else if tag == GRID_TAG {
            out.grid = Some(decode_grid(payload).map_err(SectionError::Malformed)?);
        } else if tag == LOOKS_TAG {
            out.looks = Some(decode_looks(payload).map_err(SectionError::Malformed)?);
        } else if tag == KEYS_TAG {
            if !payload.len().is_multiple_of(8) || out.keys.is_some() {
                return Err(SectionError::Malformed(format!(
                    "section \"KEYS\" of {} bytes (a multiple of 8, once)",
                    payload.len()
                )));
            }
            out.keys = Some(
                payload
                    .chunks_exact(8)
                    .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
                    .collect(),
            );
        } else if !tag[0].is_ascii_lowercase() {
            return Err(SectionError::Unknown(name));
        } else {
            out.skipped.push(name);
        }
        rest = &rest[12 + len as usize..];
    }
    Ok(out)
}

/// Tag of the optional section of observation effort (the store of looks).
const LOOKS_TAG: &[u8; 4] = b"look";
/// Bytes of the looks section before its store.
const LOOKS_HEAD: usize = 56;

/// The looks section's payload (see [`grovemap::effort`]), little-endian:
///
/// | offset | size | type | field |
/// | ---: | ---: | --- | --- |
/// | 0 | 8 | `f64` | looks per metre of free beam |
/// | 8 | 8 | `f64` | seconds one scan stands for |
/// | 16 | 1 | `u8` | flags: bit 0 NaN ranges are no return (free to the maximum range) |
/// | 17 | 7 | | zero |
/// | 24 | 32 | `u64[4]` | the look sampler's generator state (xoshiro256++) |
/// | 56 | `208 + 22 n` | | the store of looks, laid out as bytes `0 .. 208 + 22 n` of a map file (magic, version, header, columns; bandwidth kind, `hx`, `hy` and `eps` zero, unused) |
/// | `264 + 22 n` | `12 + 8 n` | | under the half-life policy only: its section `"KEYS"` as in a map file (tag, `u64` length `8 n`, `f64` keys) |
fn encode_looks(looks: &Looks) -> Vec<u8> {
    let c = looks.config();
    let s = looks.store().snapshot();
    let mut b = Vec::with_capacity(LOOKS_HEAD + HEADER_LEN + RECORD_LEN * s.len());
    b.extend_from_slice(&c.looks_per_m().to_le_bytes());
    b.extend_from_slice(&c.scan_period_s().to_le_bytes());
    b.push(u8::from(c.nan_is_no_return()));
    b.extend_from_slice(&[0u8; 7]);
    for v in looks.sampler().rng_state() {
        b.extend_from_slice(&v.to_le_bytes());
    }
    encode_store_into(&mut b, &s, (0, 0.0, 0.0, 0.0));
    b
}

/// Reads the looks section (see [`encode_looks`]); lengths are checked before anything is read.
fn decode_looks(p: &[u8]) -> std::result::Result<Looks, String> {
    let head = LOOKS_HEAD + HEADER_LEN;
    if p.len() < head {
        return Err(format!(
            "looks section has {} bytes, its header needs {head}",
            p.len()
        ));
    }
    let le = Le(p);
    let (per_m, period) = (le.f64(0), le.f64(8));
    let flags = p[16];
    if flags > 1 || p[17..24].iter().any(|&b| b != 0) {
        return Err(format!(
            "looks section: unknown flags {flags:#x} or non-zero reserved bytes 17..24"
        ));
    }
    let config = LookConfig::new(per_m, period)
        .map_err(|e| format!("looks section: {e}"))?
        .with_nan_as_no_return(flags & 1 != 0);
    let state = [le.u64(24), le.u64(32), le.u64(40), le.u64(48)];
    let sampler =
        LookSampler::from_state(config, state).map_err(|e| format!("looks section: {e}"))?;
    let st = Le(&p[LOOKS_HEAD..]);
    let version = st.u32(8);
    if st.bytes::<8>(0) != MAP_MAGIC || !(1..=MAP_FORMAT_VERSION).contains(&version) {
        return Err(format!(
            "looks section: its store does not start with the magic and a version 1 to {MAP_FORMAT_VERSION}"
        ));
    }
    let rec_len = record_len(version);
    let n64 = st.u64(200);
    // A store of looks under the half-life policy (`map --half-life-s`) is followed by its
    // section "KEYS" (tag, length 8 n, n keys), as a map's own store is.
    let keyed = st.0[24] == POLICY_HALF_LIFE;
    let per_look = rec_len as u64 + if keyed { 8 } else { 0 };
    let expected = n64
        .checked_mul(per_look)
        .and_then(|c| c.checked_add(head as u64 + if keyed { 12 } else { 0 }));
    if expected != Some(p.len() as u64) {
        return Err(format!(
            "looks section: {n64} looks need {} bytes, the section has {}",
            expected.map_or_else(|| "too many".to_owned(), |e| e.to_string()),
            p.len()
        ));
    }
    let n = n64 as usize; // fits: 22 n <= the section's length
    let mut snapshot =
        header_and_columns(&st, n, version).map_err(|e| format!("looks section: {e}"))?;
    if keyed {
        let at = HEADER_LEN + rec_len * n;
        if &st.bytes::<4>(at) != KEYS_TAG || st.u64(at + 4) != 8 * n64 {
            return Err(format!(
                "looks section: the half-life store of {n} looks lacks its section \"KEYS\" of {n} keys"
            ));
        }
        snapshot.key = (0..n).map(|i| st.f64(at + 12 + 8 * i)).collect();
    }
    let store =
        ObservationStore::from_snapshot(&snapshot).map_err(|e| format!("looks section: {e}"))?;
    Ok(Looks::new(store, sampler))
}

/// Tag of the optional classifier section: how the observations were told from structure.
const CLASSIFIER_TAG: &[u8; 4] = b"clsf";

/// The classifier section's payload, little-endian, 10 bytes: `f64` delta (m beyond the trunk
/// radius), `u16` the tag given to out-of-structure observations.
fn encode_classifier(c: &ObjectClassifier) -> Vec<u8> {
    let mut b = c.delta_m().to_le_bytes().to_vec();
    b.extend_from_slice(&c.tag().0.to_le_bytes());
    b
}

/// Reads the classifier section (see [`encode_classifier`]), validated as any
/// [`ObjectClassifier`].
fn decode_classifier(p: &[u8]) -> std::result::Result<ObjectClassifier, String> {
    if p.len() != 10 {
        return Err(format!(
            "classifier section has {} bytes, expected 10",
            p.len()
        ));
    }
    let delta = Le(p).f64(0);
    let tag = Tag(u16::from_le_bytes([p[8], p[9]]));
    ObjectClassifier::new(delta)
        .map(|c| c.with_tag(tag))
        .map_err(|e| format!("classifier section: {e}"))
}

/// Tag of the optional grid section: the map's default reconstruction grid.
const GRID_TAG: &[u8; 4] = b"grid";

/// The grid section's payload, little-endian, 32 bytes: `f64` origin x, origin y (world
/// frame, m), `f64` resolution (m per cell), `u32` width, `u32` height (cells).
fn encode_grid(grid: &GridSpec) -> Vec<u8> {
    let mut b = Vec::with_capacity(32);
    let o = grid.origin();
    for v in [o.x, o.y, grid.resolution_m()] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for v in [grid.width(), grid.height()] {
        // GridSpec caps each side far below u32::MAX (MAX_GRID_CELLS).
        b.extend_from_slice(&u32::try_from(v).unwrap_or(u32::MAX).to_le_bytes());
    }
    b
}

/// Reads the grid section (see [`encode_grid`]), validated as any [`GridSpec`].
fn decode_grid(p: &[u8]) -> std::result::Result<GridSpec, String> {
    if p.len() != 32 {
        return Err(format!("grid section has {} bytes, expected 32", p.len()));
    }
    let le = Le(p);
    let (x, y, res) = (le.f64(0), le.f64(8), le.f64(16));
    let (w, h) = (le.u32(24) as usize, le.u32(28) as usize);
    GridSpec::new(Point2::new(x, y), res, w, h).map_err(|e| format!("grid section: {e}"))
}

/// Tag of the required key section of half-life maps.
const KEYS_TAG: &[u8; 4] = b"KEYS";

/// Policy id of [`Policy::HalfLife`] at offset 24.
const POLICY_HALF_LIFE: u8 = 2;

/// Tag of the optional grove section.
const GROVE_TAG: &[u8; 4] = b"grov";

/// The grove section's payload, little-endian:
///
/// - `u8` kind: 0 regular, 1 list;
/// - regular: `u32` rows, `u32` trees per row, `f64` row spacing, tree spacing, origin x,
///   origin y, heading (rad), trunk radius; `u32` count then `(u32 row, u32 tree)` of each
///   missing tree; `u32` count then `(u32 id, f64 dx, f64 dy)` of each non-zero correction
///   (world frame, metres);
/// - list: `f64` trunk radius, `u32` count, then `(f64 x, f64 y)` per tree.
fn encode_grove(grove: &Grove) -> Vec<u8> {
    let mut b = Vec::new();
    match grove {
        Grove::Regular(g) => {
            b.push(0u8);
            let l = g.layout();
            b.extend_from_slice(&l.rows.to_le_bytes());
            b.extend_from_slice(&l.trees_per_row.to_le_bytes());
            for v in [
                l.row_spacing_m,
                l.tree_spacing_m,
                l.origin.x,
                l.origin.y,
                l.heading_rad,
                l.trunk_radius_m,
            ] {
                b.extend_from_slice(&v.to_le_bytes());
            }
            let ids = 0..g.place_count() as u32;
            let missing: Vec<(u32, u32)> = ids
                .clone()
                .filter(|&i| !g.is_present(TreeId(i)))
                .filter_map(|i| g.row_tree(TreeId(i)))
                .collect();
            b.extend_from_slice(&(missing.len() as u32).to_le_bytes());
            for (r, t) in missing {
                b.extend_from_slice(&r.to_le_bytes());
                b.extend_from_slice(&t.to_le_bytes());
            }
            let corrections: Vec<(u32, f64, f64)> = ids
                .filter_map(|i| {
                    let id = TreeId(i);
                    let (p, n) = (g.tree_position(id)?, g.nominal_position(id)?);
                    let d = p - n;
                    (d.x != 0.0 || d.y != 0.0).then_some((i, d.x, d.y))
                })
                .collect();
            b.extend_from_slice(&(corrections.len() as u32).to_le_bytes());
            for (i, dx, dy) in corrections {
                b.extend_from_slice(&i.to_le_bytes());
                b.extend_from_slice(&dx.to_le_bytes());
                b.extend_from_slice(&dy.to_le_bytes());
            }
        }
        Grove::List(l) => {
            b.push(1u8);
            b.extend_from_slice(&l.trunk_radius_m().to_le_bytes());
            b.extend_from_slice(&(l.positions().len() as u32).to_le_bytes());
            for p in l.positions() {
                b.extend_from_slice(&p.x.to_le_bytes());
                b.extend_from_slice(&p.y.to_le_bytes());
            }
        }
    }
    b
}

/// Reads the grove section (see [`encode_grove`]); every count is checked against the payload.
fn decode_grove(p: &[u8]) -> std::result::Result<Grove, String> {
    let mut at = 0usize;
    let mut take = |n: usize| -> std::result::Result<&[u8], String> {
        let s = p
            .get(at..at + n)
            .ok_or_else(|| format!("grove section ends at byte {} of {}", p.len(), at + n))?;
        at += n;
        Ok(s)
    };
    let u32_ = |s: &[u8]| u32::from_le_bytes([s[0], s[1], s[2], s[3]]);
    let f64_ = |s: &[u8]| {
        let mut a = [0u8; 8];
        a.copy_from_slice(s);
        f64::from_le_bytes(a)
    };
    let bad = |e: grovemap::Error| format!("grove section: {e}");
    let grove = match take(1)?[0] {
        0 => {
            let rows = u32_(take(4)?);
            let trees_per_row = u32_(take(4)?);
            let mut v = [0.0; 6];
            for x in &mut v {
                *x = f64_(take(8)?);
            }
            let layout = GroveLayout {
                rows,
                trees_per_row,
                row_spacing_m: v[0],
                tree_spacing_m: v[1],
                origin: Point2::new(v[2], v[3]),
                heading_rad: v[4],
                trunk_radius_m: v[5],
            };
            let n_missing = u32_(take(4)?) as usize;
            let mut missing = Vec::with_capacity(n_missing.min(p.len() / 8));
            for _ in 0..n_missing {
                missing.push((u32_(take(4)?), u32_(take(4)?)));
            }
            let mut grove = RegularGrove::new(layout)
                .and_then(|g| g.with_missing(&missing))
                .map_err(bad)?;
            let n_corr = u32_(take(4)?) as usize;
            for _ in 0..n_corr {
                let id = TreeId(u32_(take(4)?));
                let d = Vector2::new(f64_(take(8)?), f64_(take(8)?));
                grove.set_correction(id, d).map_err(bad)?;
            }
            Grove::Regular(grove)
        }
        1 => {
            let radius = f64_(take(8)?);
            let n = u32_(take(4)?) as usize;
            let mut pts = Vec::with_capacity(n.min(p.len() / 16));
            for _ in 0..n {
                pts.push(Point2::new(f64_(take(8)?), f64_(take(8)?)));
            }
            Grove::List(TreeList::new(pts, radius).map_err(bad)?)
        }
        k => return Err(format!("grove section: unknown kind {k}")),
    };
    if at != p.len() {
        return Err(format!(
            "grove section: {} bytes left over after the grove",
            p.len() - at
        ));
    }
    Ok(grove)
}
