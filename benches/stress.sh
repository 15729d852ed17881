#!/usr/bin/env bash
# The numerical-stability stress suite at full size (the test suite runs it at CI size): one
# Markdown row per case with N, steps, wall time, how it ended, the minimum density and
# energy, every figure against its bound, and the guards that acted. Exits 1 if a case fails.
# Usage: benches/stress.sh [case ...]   (the table is also written to target/stress.md)
set -euo pipefail
cd "$(dirname "$0")/.."
NEBULA_STRESS_CASES="$*" cargo test --release -q --test suite stress::full_size \
  -- --ignored --exact --nocapture | grep '^|' | tee target/stress.md
