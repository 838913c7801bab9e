//! Cells of the authors' CSV: splitting a line (with RFC 4180 quotes, which spreadsheets
//! write around a label holding a comma), quoting on the way out, and the percent escapes
//! of dgui's own `dgui` column.

/// One cell and the 1-based character column it starts at (for diagnostics).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Cell {
    pub text: String,
    pub col: usize,
}

/// Split a line into trimmed cells. An unclosed quote runs to the end of the line.
pub fn split(line: &str) -> Vec<Cell> {
    let mut out = vec![];
    let mut chars = line.chars().peekable();
    let mut col = 1;
    let mut start = 1;
    let mut text = String::new();
    let mut quoted = false;
    let mut in_quotes = false;
    while let Some(c) = chars.next() {
        col += 1;
        match c {
            '"' if in_quotes => {
                if chars.peek() == Some(&'"') {
                    chars.next();
                    col += 1;
                    text.push('"');
                } else {
                    in_quotes = false;
                }
            }
            '"' if text.trim().is_empty() && !quoted => {
                text.clear();
                in_quotes = true;
                quoted = true;
            }
            ',' if !in_quotes => {
                out.push(finish(&text, quoted, start));
                text.clear();
                quoted = false;
                start = col;
            }
            c => text.push(c),
        }
    }
    out.push(finish(&text, quoted, start));
    out
}

fn finish(text: &str, quoted: bool, col: usize) -> Cell {
    Cell {
        text: if quoted {
            text.to_string()
        } else {
            text.trim().to_string()
        },
        col,
    }
}

/// A cell as the writer puts it: quoted when it holds a comma, a quote or edge spaces.
pub fn quote(s: &str) -> String {
    if s.contains([',', '"']) || s.trim() != s {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Escape what the `dgui` column's `key=value;…` syntax (and a CSV line) cannot hold.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    let n = s.chars().count();
    for (i, c) in s.chars().enumerate() {
        // Edge spaces too: cells are trimmed when read.
        let edge = c.is_whitespace() && (i == 0 || i + 1 == n);
        if matches!(c, '%' | ';' | '=' | ',' | '"') || c.is_control() || edge {
            let mut b = [0u8; 4];
            for x in c.encode_utf8(&mut b).bytes() {
                o.push_str(&format!("%{x:02X}"));
            }
        } else {
            o.push(c);
        }
    }
    o
}

pub fn unescape(s: &str) -> Result<String, String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = s
                .get(i + 1..i + 3)
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("bad escape at '{}'", &s[i..]))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| "escapes are not UTF-8".to_string())
}

/// A piano key's note name: `C3`, `F#4`, `Bb2`, `A-1`.
pub fn is_note_name(s: &str) -> bool {
    let mut c = s.chars();
    let Some(n) = c.next() else { return false };
    if !('A'..='G').contains(&n) {
        return false;
    }
    let rest = c.as_str();
    let rest = rest.strip_prefix(['#', 'b']).unwrap_or(rest);
    let digits = rest.strip_prefix('-').unwrap_or(rest);
    (1..=2).contains(&digits.len()) && digits.bytes().all(|b| b.is_ascii_digit())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_keep_their_columns_and_quotes() {
        let c = split("A, 28,\"Lamp, kitchen\",,x");
        let t: Vec<(&str, usize)> = c.iter().map(|c| (c.text.as_str(), c.col)).collect();
        assert_eq!(
            t,
            [
                ("A", 1),
                ("28", 3),
                ("Lamp, kitchen", 7),
                ("", 23),
                ("x", 24)
            ]
        );
        assert_eq!(split("\"say \"\"hi\"\"\"")[0].text, "say \"hi\"");
        assert_eq!(split("a,")[1].text, "");
    }

    #[test]
    fn escapes_roundtrip_and_notes_are_recognised() {
        for s in ["plain", "a;b=c,d\"e%f", "line\nbreak", "ümlaut", " edge "] {
            assert_eq!(unescape(&escape(s)).unwrap(), s);
            assert!(!escape(s).contains([';', '=', ',', '\n']));
        }
        assert!(unescape("%G1").is_err());
        for n in ["C3", "F#4", "Bb2", "A-1", "G10"] {
            assert!(is_note_name(n), "{n}");
        }
        for n in ["c3", "H3", "C", "Robot Up", "C333", "-12"] {
            assert!(!is_note_name(n), "{n}");
        }
    }
}
