//! The points CSV parser (`parse_points_csv`) on arbitrary UTF-8 text.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = grovemap_io::parse_points_csv(text, "fuzz.csv".as_ref());
    }
});
