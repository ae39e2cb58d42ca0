//! Seeded, deterministic mutations of input text: byte edits, number swaps (huge, tiny, zero,
//! negative, integer overflows, copies of a neighbour for degenerate shapes), duplicated and
//! deleted lines and blocks, splices from another file, deep nesting and truncation.

pub use planner::rng::Rng;

/// The file format, for the nesting mutation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Syntax {
    Toml,
    Xml,
    Json,
}

/// Numbers that break things: huge, tiny, zero, negative, integer limits, physical extremes.
const NUMBERS: &[&str] = &[
    "0",
    "0.0",
    "-0.0",
    "-1",
    "-1e-9",
    "1e-9",
    "1e-300",
    "1e-6",
    "1e-4",
    "0.001",
    "0.5",
    "2",
    "3.0e9",
    "1e6",
    "1e12",
    "1e16",
    "1e300",
    "-1e300",
    "-1e16",
    "4294967296",
    "4294967295",
    "18446744073709551615",
    "9223372036854775807",
    "-9223372036854775808",
    "65536",
    "100000",
    "nan",
    "inf",
    "1e309",
    "6.283185307179586",
    "-3.141592653589793",
];

/// Byte ranges of the number tokens of `text`.
fn numbers(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < text.len() {
        let starts = text[i].is_ascii_digit()
            || (text[i] == b'-' && text.get(i + 1).is_some_and(|c| c.is_ascii_digit()))
                && (i == 0 || !text[i - 1].is_ascii_alphanumeric());
        let after_word = i > 0 && (text[i - 1].is_ascii_alphabetic() || text[i - 1] == b'_');
        if starts && !after_word {
            let mut j = i + 1;
            while j < text.len()
                && (text[j].is_ascii_digit()
                    || text[j] == b'.'
                    || text[j] == b'e'
                    || text[j] == b'E'
                    || ((text[j] == b'-' || text[j] == b'+') && matches!(text[j - 1], b'e' | b'E')))
            {
                j += 1;
            }
            out.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// Byte offsets of line starts (0 first).
fn line_starts(text: &[u8]) -> Vec<usize> {
    let mut v = vec![0];
    v.extend(text.iter().enumerate().filter(|(_, &c)| c == b'\n').map(|(i, _)| i + 1));
    v
}

/// A random whole-line range `[a, b)` of at most `max` lines.
fn line_range(rng: &mut Rng, text: &[u8], max: usize) -> (usize, usize) {
    let starts = line_starts(text);
    let first = rng.below(starts.len());
    let last = (first + 1 + rng.below(max)).min(starts.len());
    let end = starts.get(last).copied().unwrap_or(text.len());
    (starts[first], end)
}

fn replace(text: &mut Vec<u8>, (a, b): (usize, usize), with: &[u8]) {
    text.splice(a..b, with.iter().copied());
}

/// Text nested `depth` deep, for `syntax`.
fn nesting(syntax: Syntax, depth: usize) -> Vec<u8> {
    match syntax {
        Syntax::Xml => format!("{}{}", "<a>".repeat(depth), "</a>".repeat(depth)).into_bytes(),
        Syntax::Json => format!("\"deep\": {}0{},", "[".repeat(depth), "]".repeat(depth)).into_bytes(),
        Syntax::Toml => format!("deep = {}0{}\n", "[".repeat(depth), "]".repeat(depth)).into_bytes(),
    }
}

/// Applies one mutation to `text`; `other` is another file of the same kind (for splices).
pub fn mutate_once(rng: &mut Rng, text: &mut Vec<u8>, other: &[u8], syntax: Syntax) {
    let nums = numbers(text);
    match rng.below(16) {
        // A number token becomes an extreme value (the most useful mutation: weighted x4).
        0..=3 if !nums.is_empty() => {
            let r = *rng.pick(&nums);
            let with = rng.pick(NUMBERS).as_bytes().to_vec();
            replace(text, r, &with);
        }
        // A number scaled by a power of ten, or negated.
        4 if !nums.is_empty() => {
            let r = *rng.pick(&nums);
            let old = String::from_utf8_lossy(&text[r.0..r.1]).to_string();
            let with = match rng.below(3) {
                0 => format!("-{old}"),
                1 => format!("{old}e{}", 1 + rng.below(20)),
                _ => format!("{old}e-{}", 1 + rng.below(20)),
            };
            replace(text, r, with.as_bytes());
        }
        // A number copied onto another (duplicate points: degenerate polylines and polygons).
        5 if nums.len() >= 2 => {
            let k = rng.below(nums.len() - 1);
            let (from, to) = if rng.chance(1, 2) { (nums[k], nums[k + 1]) } else { (nums[k + 1], nums[k]) };
            let with = text[from.0..from.1].to_vec();
            replace(text, to, &with);
        }
        // Lines duplicated, a few or many times (duplicate elements, counts).
        6 | 7 => {
            let r = line_range(rng, text, 8);
            let times = if rng.chance(1, 8) { 200 + rng.below(2000) } else { 1 + rng.below(3) };
            let block = text[r.0..r.1].to_vec();
            let with: Vec<u8> = std::iter::repeat_n(block, times + 1).flatten().collect();
            replace(text, r, &with);
        }
        // Lines deleted.
        8 => {
            let r = line_range(rng, text, 6);
            replace(text, r, b"");
        }
        // Truncation.
        9 => {
            let at = rng.below(text.len() + 1);
            text.truncate(at);
        }
        // Lines spliced in from another file of the same kind.
        10 if !other.is_empty() => {
            let from = line_range(rng, other, 10);
            let at = *rng.pick(&line_starts(text));
            let block = other[from.0..from.1].to_vec();
            replace(text, (at, at), &block);
        }
        // Deep nesting at a line start.
        11 => {
            let depth = *rng.pick(&[20, 70, 300, 5000, 100_000]);
            let at = *rng.pick(&line_starts(text));
            replace(text, (at, at), &nesting(syntax, depth));
        }
        // Byte edits.
        _ => {
            let n = 1 + rng.below(4);
            for _ in 0..n {
                let at = rng.below(text.len() + 1);
                match rng.below(3) {
                    0 if at < text.len() => text[at] ^= 1 << rng.below(8),
                    1 => text.insert(at, *rng.pick(b"[]{}<>\"'=,.-0189eE\n\t #/")),
                    _ if at < text.len() => {
                        text.remove(at);
                    }
                    _ => {}
                }
            }
        }
    }
}

/// One to four stacked mutations (sometimes none: the file itself).
pub fn mutate(rng: &mut Rng, text: &[u8], other: &[u8], syntax: Syntax) -> Vec<u8> {
    let mut out = text.to_vec();
    if rng.chance(1, 64) {
        return out;
    }
    for _ in 0..1 + rng.below(4) {
        mutate_once(rng, &mut out, other, syntax);
        // Past the readers' size limits (16 MB) further growth only slows the loop down.
        if out.len() > 20 << 20 {
            out.truncate(20 << 20);
            break;
        }
    }
    out
}
