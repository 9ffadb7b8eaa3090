//! The map-file decoder (`decode_map`) on arbitrary bytes, as given and re-sealed (the
//! CRC-32 recomputed, so that mutations get past the checksum into the decoder proper).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = grovemap_io::decode_map(data, "fuzz.gmap".as_ref());
    if data.len() >= 4 {
        let mut sealed = data.to_vec();
        let n = sealed.len() - 4;
        let crc = crc32fast::hash(&sealed[..n]);
        sealed[n..].copy_from_slice(&crc.to_le_bytes());
        let _ = grovemap_io::decode_map(&sealed, "fuzz.gmap".as_ref());
    }
});
