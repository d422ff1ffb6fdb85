#!/usr/bin/env bash
# The downstream recipe (docs/results.md, "Table 3"): a dataset built from the 8 real fixation
# fields of ../shared/realdata/vr-fixations (observers simulated from each field, the field kept
# as the item's truth), every pipeline's maps by `meshgaze batch`, then `meshgaze study
# downstream` on it. Usage: scripts/downstream.sh [OUT_DIR] [extra `study downstream` flags],
# e.g. `STUDY=dgcnn scripts/downstream.sh /tmp/ds --models dgcnn --points 1024`: the study goes
# to OUT_DIR/$STUDY (default table3). Needs a release build; the simulation is skipped when its
# outputs exist, and the batch and the study resume.
set -euo pipefail
cd "$(dirname "$0")/.."
FIELDS=${FIELDS:-../shared/realdata/vr-fixations}
OUT=${1:-/tmp/meshgaze-downstream}
shift || true
BIN=${BIN:-target/release/meshgaze}
STUDY=${STUDY:-table3}
[ -d "$FIELDS" ] || { echo "no $FIELDS: nothing to run"; exit 0; }
[ -x "$BIN" ] || cargo build --release -q -p meshgaze-cli
FIELDS=$(cd "$FIELDS" && pwd)
mkdir -p "$OUT/sim"

echo "== simulate observers from each field"
manifest="$OUT/dataset.toml"
{
  for p in srs_euclidean srs_hcd vcs_euclidean vcs_hcd; do
    echo "[[pipeline]]"
    echo "sampling = { strategy = \"${p%%_*}\" }"
    echo "diffusion = { method = \"${p#*_}\" }"
    echo
  done
} > "$manifest.tmp"
for dir in "$FIELDS"/*/; do
  name=$(basename "$dir")
  sim="$OUT/sim/$name"
  if [ ! -f "$sim/simulation.json" ]; then
    $BIN simulate --mesh "$dir/mesh.ply" --truth "$dir/fixation_time.npy" --seed 1 --force \
      --out "$sim" | sed "s/^/  $name: /"
  fi
  cat >> "$manifest.tmp" <<ITEM
[[item]]
name = "$name"
mesh = "$dir/mesh.ply"
gaze = "sim/$name/recording.csv"
scene = "sim/$name/scene.toml"
truth = "sim/$name/truth.npy"

ITEM
done
mv "$manifest.tmp" "$manifest"

echo "== batch: four pipelines per item"
/usr/bin/time -f "  batch: wall %e s, peak RSS %M KB" $BIN batch --manifest "$manifest" --out "$OUT/dataset"

echo "== study downstream"
/usr/bin/time -f "  study: wall %e s, peak RSS %M KB" \
  $BIN study downstream --dataset "$OUT/dataset" --out "$OUT/$STUDY" "$@"
