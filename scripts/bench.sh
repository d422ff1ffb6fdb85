#!/usr/bin/env bash
# Benchmarks of the acquisition and ground-truth stages on the real meshes in ../shared/meshes
# (see docs/performance.md). Usage: scripts/bench.sh [OUT_DIR]. Needs a release build.
set -euo pipefail
cd "$(dirname "$0")/.."
MESHES=${MESHES:-../shared/meshes}
OUT=${1:-/tmp/meshgaze-bench}
BIN=target/release/meshgaze
[ -d "$MESHES" ] || { echo "no $MESHES: nothing to benchmark"; exit 0; }
cargo build --release -q
mkdir -p "$OUT"

echo "== acquisition: VCS replay of 22 subjects x 2250 samples"
for m in 600k_900k/dragon_vrip.ply 200k_300k/igea.ply; do
  name=$(basename "$m" .ply)
  $BIN simulate --mesh "$MESHES/$m" --seed 1 --out "$OUT/$name-sim" >/dev/null
  /usr/bin/time -f "  wall %e s, peak RSS %M KB" $BIN sample --mesh "$MESHES/$m" \
    --gaze "$OUT/$name-sim/recording.csv" --scene "$OUT/$name-sim/scene.toml" --out "$OUT/$name-vcs" 2>&1 \
    | sed "s/^/  $name: /"
done

echo "== ground truth: each method on the VCS hits"
for m in 200k_300k/igea.ply gt900k/igea_loop1.ply; do
  name=$(basename "$m" .ply)
  if [ ! -f "$OUT/$name-vcs/face_hits.npy" ]; then
    $BIN simulate --mesh "$MESHES/$m" --seed 1 --out "$OUT/$name-sim" >/dev/null
    $BIN sample --mesh "$MESHES/$m" --gaze "$OUT/$name-sim/recording.csv" \
      --scene "$OUT/$name-sim/scene.toml" --out "$OUT/$name-vcs" >/dev/null
  fi
  for method in "direct --hcd-mode geodesic" "euclidean --hcd-mode geodesic" "hcd --hcd-mode heat" "hcd --hcd-mode geodesic"; do
    # shellcheck disable=SC2086
    /usr/bin/time -f "    wall %e s, peak RSS %M KB" $BIN diffuse --mesh "$MESHES/$m" \
      --hits "$OUT/$name-vcs/face_hits.npy" --method $method --out "$OUT/$name-gt" 2>&1 | sed "s/^/  $name: /"
  done
done
