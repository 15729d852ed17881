#!/usr/bin/env bash
# Do two builds give the same results? Runs every shipped scenario, cut short, plus block-step
# and FMM variants, with each binary, and compares every output file but `summary.json` (wall
# times) and `checkpoint` (its format may change). Exits 1 if any file differs.
# Usage: benches/same_bytes.sh BEFORE_BINARY AFTER_BINARY [OUT]   (OUT default target/same_bytes)
set -uo pipefail
cd "$(dirname "$0")/.."
before=$1 after=$2 out=${3:-target/same_bytes}
rm -rf "$out"
runs() {
  local bin=$1 dir=$2
  go() {
    local name=$1; shift
    "$bin" run "$@" --threads 2 --quiet --out "$dir/$name" > /dev/null 2> "$dir/$name.err" ||
      echo "$name: exit $?" >&2
  }
  mkdir -p "$dir"
  for f in scenarios/*.ron; do
    n=$(basename "$f" .ron)
    case $n in
      vacuum_*|kelvin*|sedov_2d|noh) go "$n" "$f" --max-steps 20 ;;
      disk_collapse|spirals) go "$n" "$f" --max-steps 15 --set regions.0.spacing=0.02 ;;
      *) go "$n" "$f" --max-steps 60 ;;
    esac
  done
  local block='integrator=Leapfrog(courant: 0.6, block: true)'
  go spirals_block scenarios/spirals.ron --max-steps 40 --set regions.0.spacing=0.04 --set "$block"
  go disk_block scenarios/disk_collapse.ron --max-steps 40 --set regions.0.spacing=0.02 --set "$block"
  go disk_fmm scenarios/disk_collapse.ron --max-steps 15 --set regions.0.spacing=0.02 \
    --set 'gravity.opening=Fmm(alpha: 0.05, theta: 0.7)'
  go cooling_block scenarios/cooling.ron --max-steps 60 --set "$block"
  go sod2d_block scenarios/sod_2d.ron --max-steps 40 --set "$block"
  go keplerian_block scenarios/keplerian_ring.ron --max-steps 60 --set "$block"
}
runs "$before" "$out/before"
runs "$after" "$out/after"
files=$(find "$out/before" -type f ! -name summary.json ! -name checkpoint ! -name '*.err' | wc -l)
if diff -rq "$out/before" "$out/after" -x summary.json -x checkpoint -x '*.err'; then
  echo "same bytes: $files files"
else
  exit 1
fi
