//! Fuzz the control socket's request parser: any line, no panic; whatever it accepts is
//! printable ASCII, and every refusal is short enough for one reply line.
#![no_main]

use dgui_wire::control::{parse_request, MAX_LINE};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(line) = std::str::from_utf8(data) else {
        return;
    };
    match parse_request(line) {
        Ok(_) => assert!(line
            .trim_end_matches(['\n', '\r'])
            .bytes()
            .all(|b| b == b'\t' || (0x20..0x7f).contains(&b))),
        Err(e) => assert!(e.len() <= 2 * MAX_LINE + 400, "{} bytes", e.len()),
    }
});
