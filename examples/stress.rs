//! The stress suite at full size (or CI size with `--ci`), printed as a Markdown table:
//! `cargo run --release --example stress [-- --ci] [case ...]`.

#[path = "../tests/stress/cases.rs"]
mod cases;

use cases::{CASES, Size};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let size = if args.iter().any(|a| a == "--ci") {
        Size::Ci
    } else {
        Size::Full
    };
    let chosen: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    println!("{}", cases::TABLE_HEADER);
    let mut failed = 0;
    for (name, run) in CASES {
        if !chosen.is_empty() && !chosen.iter().any(|c| c.as_str() == *name) {
            continue;
        }
        let outcome = run(size);
        println!("{}", outcome.row());
        for f in outcome.failures() {
            eprintln!("{name}: {f}");
            failed += 1;
        }
    }
    std::process::exit(if failed == 0 { 0 } else { 1 });
}
