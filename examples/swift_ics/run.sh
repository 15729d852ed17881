#!/usr/bin/env bash
# Run nebula on the initial conditions of SWIFT's own generators, used as they are.
# Usage: examples/swift_ics/run.sh SWIFT_DIR   (a checkout of SWIFT; needs python3 with h5py
# and numpy). Writes sodShock.hdf5 and kelvinHelmholtz.hdf5 here, the runs to runs/.
set -euo pipefail
swift=$(cd "$1" && pwd)
here=$(cd "$(dirname "$0")" && pwd)
cd "$here"
python3 "$swift/examples/HydroTests/SodShock_1D/makeIC.py"
python3 "$swift/examples/HydroTests/KelvinHelmholtz_2D/makeIC.py"
cd "$here/../.."
cargo run --release -- run examples/swift_ics/sod_1d.ron --out runs/swift_sod_1d --overwrite
cargo run --release -- run examples/swift_ics/kelvin_helmholtz_2d.ron \
  --out runs/swift_kelvin_helmholtz_2d --overwrite
