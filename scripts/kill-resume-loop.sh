#!/usr/bin/env bash
# Kill a small undrained run with SIGKILL at random moments, resume it, and compare every
# output with an uninterrupted run's. Usage: scripts/kill-resume-loop.sh [KILLS] [MAX_DELAY_S]
# Run from the repository root after `cargo build --release`.
set -euo pipefail
kills=${1:-40}
max_delay=${2:-0.7}
bin=$(pwd)/target/release/poredem
work=$(mktemp -d)
cd "$work"
"$bin" template default > base.toml
# 100 discs, 2 % strain, a checkpoint every 2 rows, no plots; prepared once and reused.
sed -e 's/^particles = .*/particles = 100/' -e 's/^axial_strain = .*/axial_strain = 0.02/' \
    -e 's/^checkpoint_every_rows = .*/checkpoint_every_rows = 2/' -e 's/^plots = .*/plots = false/' \
    -e 's/^snapshots = .*/snapshots = 2/' base.toml > small.toml
sed -e 's/^experiment = .*/experiment = "prepare"/' small.toml > prepare.toml
"$bin" run prepare.toml --out prepared --quiet > /dev/null
sed -e 's|^file = .*|file = "prepared/sample.bin"|' small.toml > run.toml
"$bin" run run.toml --out reference --quiet > /dev/null
landed=0; same=0
for i in $(seq 1 "$kills"); do
  rm -rf killed
  "$bin" run run.toml --out killed --quiet > /dev/null 2>&1 &
  pid=$!
  sleep "$(python3 -c "import random; print(random.uniform(0, $max_delay))")"
  if kill -9 "$pid" 2> /dev/null; then landed=$((landed + 1)); fi
  wait "$pid" 2> /dev/null || true
  "$bin" resume killed --quiet > /dev/null 2>&1 || true
  if cmp -s killed/timeseries.csv reference/timeseries.csv \
     && diff -rq killed/snapshots reference/snapshots > /dev/null; then
    same=$((same + 1))
  else
    echo "kill $i: outputs differ"
  fi
done
echo "kills landed mid-run: $landed / $kills; identical after resume: $same / $kills"
rm -rf "$work"
