//! Seeded mutations of model files, shared by the fuzz tests of the library
//! (`tests/fuzz_models.rs`) and of the binary (`tordyn-cli/tests/fuzz_cli.rs`, through
//! `#[path]`): extreme numbers, deleted, duplicated and swapped lines, swapped names, renamed
//! keys and tables, truncation, invalid UTF-8.
//!
//! The generator is splitmix64 with a seed per mutant, not a crate: a run is reproducible from
//! the seed printed on failure, on every platform, without a dependency.
#![allow(dead_code)]

use std::ops::Range;

/// splitmix64 (Steele, Lea, Flood 2014): tiny, full-period, good enough to pick mutations.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// One mutated model file and how it was made.
pub struct Mutant {
    pub seed: u64,
    /// The mutations applied, in order (for the failure report).
    pub ops: Vec<String>,
    pub bytes: Vec<u8>,
}

impl Mutant {
    /// Seed, operations and text, for a failure message.
    pub fn describe(&self) -> String {
        format!(
            "seed {:#x}, mutations {:?}\n--- mutant ---\n{}\n--- end ---",
            self.seed,
            self.ops,
            String::from_utf8_lossy(&self.bytes)
        )
    }
}

/// Replacements for a number: zeros, negatives, denormals, overflow, NaN/inf spellings, huge
/// integers, and (marked `*`) a factor on the value found.
const NUMBERS: &[&str] = &[
    "0",
    "0.0",
    "-0.0",
    "-1",
    "-1.0",
    "1e-300",
    "5e-324",
    "1e308",
    "1.7976931348623157e308",
    "1e400",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "99999999999999999999",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551615",
    "1",
    "2",
    "*1e6",
    "*1e-6",
    "*1e6",
    "*1e-6",
    "*-1",
    "\"1.0\"",
];

/// Lines inserted after a table header: keys that exist somewhere in the schema, with odd
/// values, to reach the validation of optional keys.
const LINES: &[&str] = &[
    "fixed = true",
    "external_damping_nms_per_rad = 1e308",
    "inner_diameter_m = 0.0329",
    "inner_diameter_m = 1.0",
    "position_m = 1e9",
    "position_m = -0.0",
    "damping_nms_per_rad = 1e300",
    "retardation_time_s = 1e10",
    "extrapolate = true",
    "max_current_a = 1e308",
    "mass = \"lumped\"",
    "kind = \"step\"",
    "kind = \"chirp\"",
    "kind = \"angle\"",
    "station = \"\"",
    "element = \"nonexistent\"",
    "current_a = []",
    "current_a = [0.0]",
    "friction_torque_nm = [1.0, 0.0, 0.5]",
    "law = \"bingham\"",
    "time_s = 1e-300",
];

/// Spans of numeric literals outside strings and comments.
pub fn numbers(text: &str) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let b = line.as_bytes();
        let mut i = 0;
        let mut in_string = false;
        while i < b.len() {
            let c = b[i];
            if in_string {
                in_string = c != b'"';
                i += 1;
                continue;
            }
            if c == b'"' {
                in_string = true;
            } else if c == b'#' {
                break;
            } else if c.is_ascii_digit() || ((c == b'-' || c == b'+') && i + 1 < b.len()) {
                let prev = if i == 0 { b' ' } else { b[i - 1] };
                let starts_value = matches!(prev, b' ' | b'=' | b'[' | b',');
                let digit_next = c.is_ascii_digit() || b[i + 1].is_ascii_digit();
                if starts_value && digit_next {
                    let start = i;
                    i += 1;
                    let exponent_sign = |i: usize| matches!(b[i - 1], b'e' | b'E');
                    while i < b.len()
                        && (b[i].is_ascii_digit()
                            || matches!(b[i], b'.' | b'e' | b'E' | b'_')
                            || (matches!(b[i], b'+' | b'-') && exponent_sign(i)))
                    {
                        i += 1;
                    }
                    out.push(offset + start..offset + i);
                    continue;
                }
            }
            i += 1;
        }
        offset += line.len();
    }
    out
}

/// Spans of the contents of double-quoted strings (without the quotes) outside comments.
pub fn strings(text: &str) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let mut start = None;
        for (i, c) in line.char_indices() {
            match (c, start) {
                ('#', None) => break,
                ('"', None) => start = Some(i + 1),
                ('"', Some(s)) => {
                    out.push(offset + s..offset + i);
                    start = None;
                }
                _ => {}
            }
        }
        offset += line.len();
    }
    out
}

/// Spans of keys (`key = ...`) and of table names (`[name]`, `[[name]]`).
fn keys_and_headers(text: &str) -> (Vec<Range<usize>>, Vec<Range<usize>>) {
    let (mut keys, mut headers) = (Vec::new(), Vec::new());
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let indent = line.len() - line.trim_start().len();
        let body = line.trim_start();
        if body.starts_with('[') {
            let open = body.bytes().take_while(|&c| c == b'[').count();
            if let Some(close) = body.find(']') {
                headers.push(offset + indent + open..offset + indent + close);
            }
        } else if let Some(eq) = body.find(" =") {
            if !body.starts_with('#') {
                keys.push(offset + indent..offset + indent + eq);
            }
        }
        offset += line.len();
    }
    (keys, headers)
}

fn replace(text: &mut String, span: Range<usize>, with: &str) {
    text.replace_range(span, with);
}

/// Factors and values for a value-only mutant: mostly scalings, which keep a model valid more
/// often and so reach the analyses with stiff, soft, heavy or light parts.
const SCALINGS: &[&str] = &[
    "*1e6",
    "*1e-6",
    "*1e3",
    "*1e-3",
    "*10",
    "*0.1",
    "*1.0000001",
    "*0.5",
    "*2",
    "0",
    "5e-324",
    "1e308",
];

/// One text mutation (only a number's when `values_only`); returns its description.
fn mutate_text(text: &mut String, rng: &mut Rng, values_only: bool) -> String {
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    let n_lines = lines.len().max(1);
    match if values_only { 0 } else { rng.below(12) } {
        0..=3 => {
            let spans = numbers(text);
            if spans.is_empty() {
                return "no number".into();
            }
            let span = rng.pick(&spans).clone();
            let found = text[span.clone()].to_string();
            let choice = *rng.pick(if values_only { SCALINGS } else { NUMBERS });
            let new = match choice.strip_prefix('*') {
                Some(factor) => {
                    let v: f64 = found.replace('_', "").parse().unwrap_or(1.0);
                    let f: f64 = factor.parse().unwrap();
                    format!("{:e}", v * f)
                }
                None => choice.to_string(),
            };
            replace(text, span, &new);
            format!("number {found} -> {new}")
        }
        4 => {
            let i = rng.below(n_lines);
            let removed = lines.get(i).unwrap_or(&"").to_string();
            *text = lines
                .iter()
                .enumerate()
                .filter(|&(k, _)| k != i)
                .map(|(_, l)| *l)
                .collect();
            format!("delete line {}: {}", i + 1, removed.trim_end())
        }
        5 => {
            let i = rng.below(n_lines);
            let mut out: Vec<&str> = lines.clone();
            if let Some(l) = lines.get(i) {
                out.insert(i, l);
            }
            *text = out.concat();
            format!("duplicate line {}", i + 1)
        }
        6 => {
            let (i, j) = (rng.below(n_lines), rng.below(n_lines));
            let mut out: Vec<&str> = lines.clone();
            if i < out.len() && j < out.len() {
                out.swap(i, j);
            }
            *text = out.concat();
            format!("swap lines {} and {}", i + 1, j + 1)
        }
        7 => {
            let spans = strings(text);
            if spans.len() < 2 {
                return "no strings".into();
            }
            let (a, b) = (rng.pick(&spans).clone(), rng.pick(&spans).clone());
            let (first, second) = if a.start <= b.start { (a, b) } else { (b, a) };
            if first.end > second.start {
                return "same string".into();
            }
            let (s1, s2) = (
                text[first.clone()].to_string(),
                text[second.clone()].to_string(),
            );
            replace(text, second, &s1);
            replace(text, first, &s2);
            format!("swap names `{s1}` and `{s2}`")
        }
        8 => {
            let spans = strings(text);
            if spans.is_empty() {
                return "no strings".into();
            }
            let span = rng.pick(&spans).clone();
            let new = match rng.below(4) {
                0 => String::new(),
                1 => "\u{e9}t\u{e9}".to_string(),
                _ => text[rng.pick(&spans).clone()].to_string(),
            };
            let old = text[span.clone()].to_string();
            replace(text, span, &new);
            format!("string `{old}` -> `{new}`")
        }
        9 => {
            let (keys, _) = keys_and_headers(text);
            if keys.is_empty() {
                return "no keys".into();
            }
            let span = rng.pick(&keys).clone();
            let old = text[span.clone()].to_string();
            let new = if rng.below(2) == 0 {
                format!("{old}x")
            } else {
                text[rng.pick(&keys).clone()].to_string()
            };
            replace(text, span, &new);
            format!("key {old} -> {new}")
        }
        10 => {
            let (_, headers) = keys_and_headers(text);
            if headers.is_empty() {
                return "no headers".into();
            }
            let span = rng.pick(&headers).clone();
            let old = text[span.clone()].to_string();
            let new = match rng.below(3) {
                0 => format!("{old}s"),
                1 => format!("{old}.extra"),
                _ => text[rng.pick(&headers).clone()].to_string(),
            };
            replace(text, span, &new);
            format!("table [{old}] -> [{new}]")
        }
        _ => {
            let (_, headers) = keys_and_headers(text);
            let line = *rng.pick(LINES);
            let at = if headers.is_empty() {
                0
            } else {
                let h = rng.pick(&headers).end;
                text[h..].find('\n').map_or(text.len(), |n| h + n + 1)
            };
            text.insert_str(at, &format!("{line}\n"));
            format!("insert `{line}`")
        }
    }
}

/// A mutant of `base`: one to three text mutations, then sometimes a truncation or invalid
/// UTF-8 bytes (byte-level, so last).
pub fn mutant(base: &[u8], seed: u64) -> Mutant {
    let mut rng = Rng::new(seed);
    let mut text = String::from_utf8(base.to_vec()).expect("base model is UTF-8");
    let mut ops = Vec::new();
    let byte_op = rng.below(8);
    let text_ops = if byte_op < 2 {
        rng.below(2)
    } else {
        1 + rng.below(3)
    };
    for _ in 0..text_ops {
        ops.push(mutate_text(&mut text, &mut rng, false));
    }
    let mut bytes = text.into_bytes();
    match byte_op {
        0 => {
            let at = rng.below(bytes.len() + 1);
            bytes.truncate(at);
            ops.push(format!("truncate at byte {at}"));
        }
        1 => {
            const BAD: &[&[u8]] = &[
                b"\xff",
                b"\xc3",
                b"\xe9",
                b"\xed\xa0\x80",
                b"\xf8\x88\x80\x80\x80",
                b"\x00",
                b"\xef\xbb\xbf",
            ];
            let bad = *rng.pick(BAD);
            let at = rng.below(bytes.len() + 1);
            bytes.splice(at..at, bad.iter().copied());
            ops.push(format!("insert bytes {bad:02x?} at {at}"));
        }
        _ => {}
    }
    Mutant { seed, ops, bytes }
}

/// A mutant of `base` with one to three numbers scaled or replaced (see [`SCALINGS`]).
pub fn value_mutant(base: &[u8], seed: u64) -> Mutant {
    let mut rng = Rng::new(seed);
    let mut text = String::from_utf8(base.to_vec()).expect("base model is UTF-8");
    let ops = (0..1 + rng.below(3))
        .map(|_| mutate_text(&mut text, &mut rng, true))
        .collect();
    Mutant {
        seed,
        ops,
        bytes: text.into_bytes(),
    }
}
