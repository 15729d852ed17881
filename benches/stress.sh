#!/usr/bin/env bash
# The numerical-stability stress suite at full size (tests/stress.rs runs it at CI size):
# one Markdown row per case with N, steps, wall time, how it ended, the minimum density and
# energy, every figure against its bound, and the guards that acted. Exits 1 if a case fails.
# Usage: benches/stress.sh [case ...] [--ci]   (the table is also written to target/stress.md)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q --example stress
./target/release/examples/stress "$@" | tee target/stress.md
