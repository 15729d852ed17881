#!/usr/bin/env bash
# Run time against error: Toro test 5 (the paper's Fig. 1) at several resolutions.
# Prints particles per unit length, steps, wall seconds and the L1 errors on [0, 1].
# Usage: benches/toro5_sweep.sh [N ...]   (default: 200 400 800 1600 3200)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q
out=$(mktemp -d)
echo "| per unit length | particles | steps | wall s | L1 rho | L1 v | L1 p | L1 u |"
echo "|---|---|---|---|---|---|---|---|"
for n in "${@:-200 400 800 1600 3200}"; do
  for k in $n; do
    dl=$(python3 -c "print(1/$k)")
    dr=$(python3 -c "print(1/$k*5.99924/5.99242)")
    ./target/release/nebula run scenarios/toro5_800.ron --quiet --out "$out/$k" \
      --set "regions.0.spacing=$dl" --set "regions.1.spacing=$dr" \
      --set outputs.profile_plot=false --set outputs.snapshots=false > /dev/null
    python3 - "$out/$k/summary.json" "$k" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); l = s["verify"]["L1"]
print(f"| {sys.argv[2]} | {s['particles']} | {s['steps']} | {s['wall_seconds']:.1f} | "
      f"{l['rho']:.4f} | {l['v']:.4f} | {l['p']:.3f} | {l['u']:.3f} |")
PY
  done
done
rm -rf "$out"
