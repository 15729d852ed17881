#!/usr/bin/env bash
# The paper's Figs. 2 and 3: the three initial arrangements at 400 x 400 particles, run to
# t = 0.5, their maps with cuts and the particle arrangements collected into one folder.
# Usage: benches/paper_figures.sh [OUT]   (default OUT: runs/figures_2_3)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/figures_2_3}
cargo build --release -q
mkdir -p "$out"
for arrangement in rows staggered staggered_random; do
  run=runs/vacuum_$arrangement
  ./target/release/nebula run "scenarios/vacuum_$arrangement.ron" --out "$run" --quiet \
    | tee "$out/$arrangement.txt"
  cp "$run/maps/particles_0000.png" "$out/${arrangement}_initial.png"
  cp "$run/maps/map_0002.png" "$out/${arrangement}_t0.5.png"
  cp "$run/maps/particles_0002.png" "$out/${arrangement}_particles_t0.5.png"
done
echo "figures in $out"
