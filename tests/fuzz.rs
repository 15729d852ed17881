//! Fuzzing the command line with mutated scenarios: a seeded mutator (deletions, swaps,
//! extreme numbers, NaN and infinities, huge strings and counts, wrong types, truncation,
//! bytes that are not UTF-8) over every shipped scenario, made small first so that accepted
//! mutants run in a moment. Every mutant must be answered with exit 0 (ran, or stopped
//! cleanly), 1 (the run went unphysical and said where) or 2 (refused, with `file:line:col`
//! and nothing written), within the time limit, and never a panic or an abort.
//!
//! `NEBULA_FUZZ_MUTANTS` (default 240) and `NEBULA_FUZZ_SEED` (default 1) choose the run; the
//! files under `tests/fuzz_regressions/` (inputs that once failed) are checked every time.

use crate::common;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Longest a mutant may take, check and run together, before it counts as a hang.
const TIME_LIMIT: Duration = Duration::from_secs(60);

/// A shipped scenario made small: coarse lattices, short runs.
fn shrunk(text: &str, dimension_1: bool) -> String {
    let mut out = String::new();
    for line in text.lines() {
        let mut line = line.to_string();
        for (key, value) in [
            ("spacing: ", if dimension_1 { "0.01" } else { "0.05" }),
            ("end_time: ", "0.005"),
        ] {
            if let Some(at) = line.find(key) {
                let start = at + key.len();
                let end = line[start..]
                    .find(|c: char| !(c.is_ascii_digit() || ".eE-+".contains(c)))
                    .map_or(line.len(), |k| start + k);
                line.replace_range(start..end, value);
            }
        }
        out.push_str(&line);
        out.push('\n');
    }
    out
}

/// Spans of numbers in `text`.
fn numbers(text: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut k = 0;
    while k < text.len() {
        let starts = text[k].is_ascii_digit()
            || (text[k] == b'-' && text.get(k + 1).is_some_and(u8::is_ascii_digit));
        let inside_word = k > 0 && (text[k - 1].is_ascii_alphanumeric() || text[k - 1] == b'_');
        if starts && !inside_word {
            let start = k;
            k += 1;
            while k < text.len() && (text[k].is_ascii_digit() || b".eE-+".contains(&text[k])) {
                k += 1;
            }
            spans.push((start, k));
        } else {
            k += 1;
        }
    }
    spans
}

const EXTREMES: &[&str] = &[
    "1e308",
    "-1e308",
    "5e-324",
    "0",
    "-0.0",
    "NaN",
    "inf",
    "-inf",
    "1e-300",
    "4294967296",
    "18446744073709551615",
    "99999999999999999999",
    "-1",
    "1e9",
    "1e-9",
    "0.6",
    "3",
];
const WRONG_TYPES: &[&str] = &[
    "\"text\"",
    "true",
    "[]",
    "()",
    "Some(1.0)",
    "None",
    "[1.0, 2.0, 3.0, 4.0]",
    "Box()",
];

/// One mutant of `base`.
fn mutate(base: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut t = base.to_vec();
    let rounds = 1 + rng.random_range(0..3);
    for _ in 0..rounds {
        let nums = numbers(&t);
        let at = rng.random_range(0..t.len().max(1));
        match rng.random_range(0..10) {
            0 => {
                let len = rng.random_range(1..40).min(t.len() - at.min(t.len()));
                t.drain(at..at + len);
            }
            1 => {
                let mut lines: Vec<Vec<u8>> =
                    t.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect();
                let (a, b) = (
                    rng.random_range(0..lines.len()),
                    rng.random_range(0..lines.len()),
                );
                lines.swap(a, b);
                t = lines.join(&b'\n');
            }
            2 | 3 if !nums.is_empty() => {
                let (s, e) = nums[rng.random_range(0..nums.len())];
                let v = EXTREMES[rng.random_range(0..EXTREMES.len())];
                t.splice(s..e, v.bytes());
            }
            4 if !nums.is_empty() => {
                let (s, e) = nums[rng.random_range(0..nums.len())];
                let v = WRONG_TYPES[rng.random_range(0..WRONG_TYPES.len())];
                t.splice(s..e, v.bytes());
            }
            5 => {
                let huge = format!("\"{}\"", "x".repeat(rng.random_range(1000..100_000)));
                match t.iter().position(|&b| b == b'"') {
                    Some(q) if rng.random_bool(0.5) => {
                        let close = t[q + 1..]
                            .iter()
                            .position(|&b| b == b'"')
                            .map_or(t.len(), |k| q + 2 + k);
                        t.splice(q..close, huge.bytes());
                    }
                    _ => {
                        t.splice(at..at, huge.bytes());
                    }
                }
            }
            6 if !nums.is_empty() => {
                let (s, e) = nums[rng.random_range(0..nums.len())];
                let v = ["4000000000", "100000000000", "65536", "1000000"][rng.random_range(0..4)];
                t.splice(s..e, v.bytes());
            }
            7 => t.truncate(at),
            8 => {
                let bad: &[u8] =
                    [&[0xff][..], &[0xc3], &[0xe2, 0x82], &[0]][rng.random_range(0..4)];
                t.splice(at..at, bad.iter().copied());
            }
            _ => {
                let lines: Vec<&[u8]> = t.split(|&b| b == b'\n').collect();
                let k = rng.random_range(0..lines.len());
                let mut copy = lines[k].to_vec();
                copy.push(b'\n');
                let pos = lines[..k].iter().map(|l| l.len() + 1).sum::<usize>();
                t.splice(pos..pos, copy);
            }
        }
    }
    t
}

/// What happened to one input.
#[derive(Debug, PartialEq, Eq, Hash, Clone, Copy)]
enum Verdict {
    Ran,
    Unphysical,
    Refused,
}

/// Run `nebula` with `args`, killing it at the deadline: `(exit code, stderr)`, `None` for a
/// hang.
fn nebula(args: &[&str], deadline: Instant) -> Option<(Option<i32>, String)> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_nebula"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary starts");
    let mut stderr = child.stderr.take().expect("piped");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut stderr, &mut s);
        s
    });
    loop {
        if let Some(status) = child.try_wait().expect("wait works") {
            return Some((status.code(), reader.join().unwrap_or_default()));
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Check, then (if accepted) run, one scenario file; `Err` says how the contract broke.
fn try_input(file: &Path, out: &Path) -> Result<Verdict, String> {
    let deadline = Instant::now() + TIME_LIMIT;
    let name = file.file_name().unwrap().to_string_lossy().to_string();
    let f = file.to_str().unwrap();
    let (code, err) = nebula(&["check", f, "--max-particles", "20000"], deadline)
        .ok_or_else(|| "check hung".to_string())?;
    let refused = |code: Option<i32>, err: &str| -> Result<Verdict, String> {
        if err.contains("panicked") {
            return Err(format!("panic: {err}"));
        }
        match code {
            Some(2) => {
                let located = err.lines().any(|l| {
                    l.split_once(&format!("{name}:")).is_some_and(|(_, rest)| {
                        let mut parts = rest.splitn(3, ':');
                        parts.next().is_some_and(|p| p.parse::<usize>().is_ok())
                            && parts.next().is_some_and(|p| p.parse::<usize>().is_ok())
                    })
                });
                if !located {
                    return Err(format!("exit 2 without {name}:line:col: {err}"));
                }
                if out.exists() {
                    return Err("a refused scenario wrote output".into());
                }
                Ok(Verdict::Refused)
            }
            other => Err(format!("exit {other:?}: {err}")),
        }
    };
    if code != Some(0) {
        return refused(code, &err);
    }
    let o = out.to_str().unwrap();
    let args = [
        "run",
        f,
        "--out",
        o,
        "--quiet",
        "--threads",
        "1",
        "--max-particles",
        "20000",
        "--max-steps",
        "300",
    ];
    let (code, err) = nebula(&args, deadline).ok_or_else(|| "run hung".to_string())?;
    if err.contains("panicked") {
        return Err(format!("panic: {err}"));
    }
    match code {
        Some(0) => Ok(Verdict::Ran),
        Some(1) if err.contains("run stopped:") || err.contains("error:") => {
            Ok(Verdict::Unphysical)
        }
        Some(2) => refused(code, &err),
        other => Err(format!("run exit {other:?}: {err}")),
    }
}

fn shipped() -> Vec<(String, Vec<u8>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    files.sort();
    files
        .iter()
        .map(|p| {
            let text = std::fs::read_to_string(p).unwrap();
            let one_d = text.contains("dimension: 1");
            let stem = p.file_stem().unwrap().to_string_lossy().to_string();
            (stem, shrunk(&text, one_d).into_bytes())
        })
        .collect()
}

/// Try every input on two workers; the failures, and the count of each verdict.
fn try_all(dir: &Path, inputs: Vec<(String, Vec<u8>)>) -> (Vec<String>, [usize; 3]) {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results = std::sync::Mutex::new((Vec::new(), [0usize; 3]));
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some((name, bytes)) = inputs.get(k) else {
                        break;
                    };
                    let file = dir.join(format!("{name}.ron"));
                    std::fs::write(&file, bytes).unwrap();
                    let out = dir.join(format!("{name}_out"));
                    let result = try_input(&file, &out);
                    let mut r = results.lock().unwrap();
                    match result {
                        Ok(v) => r.1[v as usize] += 1,
                        Err(e) => r.0.push(format!(
                            "{name}: {}",
                            e.chars().take(400).collect::<String>()
                        )),
                    }
                    let _ = std::fs::remove_dir_all(&out);
                }
            });
        }
    });
    results.into_inner().unwrap()
}

#[test]
fn mutated_scenarios_never_panic_abort_or_hang() {
    let count: usize = std::env::var("NEBULA_FUZZ_MUTANTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(240);
    let seed: u64 = std::env::var("NEBULA_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let bases = shipped();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mutants: Vec<(String, Vec<u8>)> = (0..count)
        .map(|k| {
            let (name, base) = &bases[k % bases.len()];
            (format!("{name}_{seed}_{k}"), mutate(base, &mut rng))
        })
        .collect();
    let dir = common::scratch("fuzz");
    let (failures, [ran, unphysical, refused]) = try_all(&dir, mutants);
    println!(
        "{count} mutants (seed {seed}): exit 0 {ran}, exit 1 {unphysical}, exit 2 {refused}, failures {}",
        failures.len()
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert_eq!(ran + unphysical + refused, count);
    // The mutator must reach past the parser: some mutants run.
    assert!(ran > 0 && refused > 0, "ran {ran}, refused {refused}");
}

#[test]
fn inputs_that_once_failed_are_answered() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz_regressions");
    let mut inputs: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .map(|p| {
            (
                p.file_stem().unwrap().to_string_lossy().to_string(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    inputs.sort();
    assert!(inputs.len() >= 10, "the regression files are missing");
    let scratch = common::scratch("fuzz_regressions");
    let (failures, _) = try_all(&scratch, inputs);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
