#!/usr/bin/env bash
# Benchmarks of the acquisition and ground-truth stages on the real meshes in ../shared/meshes
# (see docs/performance.md). Usage: [CASES="acquisition gt gaze xdf"] scripts/bench.sh [OUT_DIR].
# Needs a release build.
set -euo pipefail
cd "$(dirname "$0")/.."
MESHES=${MESHES:-../shared/meshes}
OUT=${1:-/tmp/meshgaze-bench}
BIN=target/release/meshgaze
[ -d "$MESHES" ] || { echo "no $MESHES: nothing to benchmark"; exit 0; }
cargo build --release -q
mkdir -p "$OUT"
CASES=" ${CASES:-acquisition gt gaze xdf} "

if [[ $CASES == *" acquisition "* ]]; then
echo "== acquisition: VCS replay of 22 subjects x 2250 samples"
for m in 600k_900k/dragon_vrip.ply 200k_300k/igea.ply; do
  name=$(basename "$m" .ply)
  $BIN simulate --mesh "$MESHES/$m" --seed 1 --force --out "$OUT/$name-sim" >/dev/null
  /usr/bin/time -f "  wall %e s, peak RSS %M KB" $BIN sample --mesh "$MESHES/$m" \
    --gaze "$OUT/$name-sim/recording.csv" --scene "$OUT/$name-sim/scene.toml" --force --out "$OUT/$name-vcs" 2>&1 \
    | sed "s/^/  $name: /"
done

fi

if [[ $CASES == *" gt "* ]]; then
echo "== ground truth: each method on the VCS hits"
for m in 200k_300k/igea.ply gt900k/igea_loop1.ply; do
  name=$(basename "$m" .ply)
  if [ ! -f "$OUT/$name-vcs/face_hits.npy" ]; then
    $BIN simulate --mesh "$MESHES/$m" --seed 1 --force --out "$OUT/$name-sim" >/dev/null
    $BIN sample --mesh "$MESHES/$m" --gaze "$OUT/$name-sim/recording.csv" \
      --scene "$OUT/$name-sim/scene.toml" --force --out "$OUT/$name-vcs" >/dev/null
  fi
  for method in "direct" "euclidean" "hcd --hcd-mode heat" "hcd --hcd-mode geodesic"; do
    # shellcheck disable=SC2086
    /usr/bin/time -f "    wall %e s, peak RSS %M KB" $BIN diffuse --mesh "$MESHES/$m" \
      --hits "$OUT/$name-vcs/face_hits.npy" --method $method --force --out "$OUT/$name-gt" 2>&1 | sed "s/^/  $name: /"
  done
done
fi

# Times casting the simulated recording of $1 from canonical CSV against converting the per-subject
# logs that example $2 writes (with extension $3) by `convert ${4...}` and casting the result.
adapter_case() {
  local m=$1 example=$2 ext=$3
  shift 3
  local name
  name=$(basename "$m" .ply)
  [ -f "$OUT/$name-sim/recording.csv" ] || $BIN simulate --mesh "$MESHES/$m" --seed 1 --force --out "$OUT/$name-sim" >/dev/null
  cargo run --release -q -p meshgaze-gaze --example "$example" -- "$OUT/$name-sim/recording.csv" "$OUT/$name-$example"
  cast_canonical() {
    $BIN sample --mesh "$MESHES/$m" --gaze "$OUT/$name-sim/recording.csv" --scene "$OUT/$name-sim/scene.toml" \
      --force --out "$OUT/$name-canonical" >/dev/null 2>>"$OUT/stderr.log"
  }
  convert_and_cast() {
    $BIN convert "$@" --in "$OUT/$name-$example"/*."$ext" --out "$OUT/$name-converted.csv" >/dev/null 2>>"$OUT/stderr.log"
    $BIN sample --mesh "$MESHES/$m" --gaze "$OUT/$name-converted.csv" --scene "$OUT/$name-sim/scene.toml" \
      --force --out "$OUT/$name-converted" >/dev/null 2>>"$OUT/stderr.log"
  }
  local TIMEFORMAT='%R %U %S' a b
  for round in 1 2 3; do
    # Wall, user and system seconds of each step, children included.
    a=$( { time cast_canonical; } 2>&1 )
    b=$( { time convert_and_cast "$@"; } 2>&1 )
    echo "$a $b" | awk -v r="$round" '{ printf "  round %s: canonical %.2f s (CPU %.2f s), convert + cast %.2f s (CPU %.2f s), ratio %.3f (CPU %.3f)\n", r, $1, $2 + $3, $4, $5 + $6, $4 / $1, ($5 + $6) / ($2 + $3) }'
    if cmp -s "$OUT/$name-canonical/face_hits.npy" "$OUT/$name-converted/face_hits.npy"; then
      echo "  face_hits.npy identical"
    else
      echo "  face_hits.npy differs (the converted CSV holds 7 decimals)"
    fi
  done
}

if [[ $CASES == *" gaze "* ]]; then
echo "== gaze adapters: casting a 22-subject VCS recording from canonical CSV vs converted OpenXR logs"
adapter_case 200k_300k/igea.ply openxr_logs csv --from openxr --eye-frame world
fi

if [[ $CASES == *" xdf "* ]]; then
echo "== xdf: casting a 22-subject VCS recording from canonical CSV vs converted XDF files (gaze + pose streams)"
adapter_case 200k_300k/igea.ply xdf_session xdf --from xdf --source-frame openxr
fi
