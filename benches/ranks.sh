#!/usr/bin/env bash
# The same bytes at any rank count, and the wall times: runs SCENARIO with the `--set`s alone
# and on 1-4 ranks of mpirun (one thread each, oversubscribed past the cores), compares every
# snapshot and diagnostics.csv with cmp, and prints one line of wall times and differing files.
# Usage: benches/ranks.sh BINARY NAME SCENARIO [SET...]   (BINARY built with --features mpi)
# Environment: OUT (default target/ranks), FLAGS (more flags for every run, e.g. --max-steps 50).
set -uo pipefail
bin=$1 name=$2 scenario=$3
shift 3
sets=()
for s in "$@"; do sets+=(--set "$s"); done
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
out=${OUT:-target/ranks}/$name
rm -rf "$out"
timed() {
  local start=$EPOCHREALTIME
  # shellcheck disable=SC2086
  "$@" --quiet --threads 1 ${FLAGS:-} "${sets[@]}" > /dev/null || echo "$name: exit $?" >&2
  echo "$EPOCHREALTIME - $start" | bc
}
line="$name: alone $(timed "$bin" run "$scenario" --out "$out/alone") s"
for n in 1 2 3 4; do
  wall=$(timed mpirun -np $n --oversubscribe "$bin" run "$scenario" --out "$out/ranks$n")
  files=0 differ=0
  for f in "$out"/alone/diagnostics.csv "$out"/alone/snapshots/*; do
    files=$((files + 1))
    cmp -s "$f" "$out/ranks$n/${f#"$out"/alone/}" || differ=$((differ + 1))
  done
  line="$line; $n ranks $wall s, $differ of $files files differ"
done
echo "$line"
