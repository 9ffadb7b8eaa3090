//! The map-file decoder (`decode_map`) on arbitrary bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = grovemap_io::decode_map(data, "fuzz.gmap".as_ref());
});
