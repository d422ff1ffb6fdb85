#!/usr/bin/env bash
# Benchmarks of the acquisition and ground-truth stages on the real meshes in ../shared/meshes
# (see docs/performance.md). Usage: [CASES="acquisition gt gaze xdf batch predict peer"] scripts/bench.sh [OUT_DIR].
# The peer case alternates `sample` of OLD_BIN, of this build and scripts/peer_sample.py (PEER_PYTHON,
# a Python with numpy, trimesh and embreex) on dragon_vrip, ROUNDS times.
# The batch case uses the 8 fields of ../shared/realdata/vr-fixations (REALDATA) and compares
# with one map per process of OLD_BIN (default: this build).
# Needs a release build.
set -euo pipefail
cd "$(dirname "$0")/.."
MESHES=${MESHES:-../shared/meshes}
OUT=${1:-/tmp/meshgaze-bench}
BIN=target/release/meshgaze
REALDATA=${REALDATA:-../shared/realdata/vr-fixations}
[ -d "$MESHES" ] || [ -d "$REALDATA" ] || { echo "no $MESHES: nothing to benchmark"; exit 0; }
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

if [[ $CASES == *" batch "* ]] && [ -d "$REALDATA" ]; then
echo "== batch: one map per participant of 22 simulated observers (VCS) on the 8 real fields"
OLD_BIN=${OLD_BIN:-$BIN}
B="$OUT/batch"
mkdir -p "$B"
fields=(bunny camel cow dragon fandisk horse igea vase)
for m in "${fields[@]}"; do
  if [ ! -f "$B/$m-hits/face_hits_by_subject.npz" ]; then
    $BIN simulate --mesh "$REALDATA/$m/mesh.ply" --truth "$REALDATA/$m/fixation_time.npy" \
      --observers 22 --seed 1 --force --out "$B/$m-sim" >/dev/null
    $BIN sample --mesh "$REALDATA/$m/mesh.ply" --gaze "$B/$m-sim/recording.csv" \
      --scene "$B/$m-sim/scene.toml" --force --out "$B/$m-hits" >/dev/null
  fi
done
for mode in heat geodesic; do
  {
    printf '[defaults]\nper_subject_maps = true\n\n[[pipeline]]\nname = "map"\ndiffusion = { hcd_mode = "%s" }\n\n' "$mode"
    for m in "${fields[@]}"; do
      printf '[[item]]\nname = "%s"\nmesh = "%s"\nhits = "%s"\n\n' "$m" "$(realpath "$REALDATA/$m/mesh.ply")" \
        "$(realpath "$B/$m-hits/face_hits_by_subject.npz")"
    done
  } > "$B/$mode.toml"
  # One map per process (the old way), on the first 3 participants of 3 fields, then the batch.
  echo "  $mode: $(uptime)"
  start=$(date +%s.%N)
  n=0
  for m in bunny dragon igea; do
    for subject in P01 P02 P03; do
      $OLD_BIN diffuse --mesh "$REALDATA/$m/mesh.ply" --hits "$B/$m-hits/face_hits_by_subject.npz" \
        --subject $subject --hcd-mode "$mode" --force --out "$B/$m-$subject-$mode" >/dev/null
      n=$((n + 1))
    done
  done
  old=$(echo "$n / ($(date +%s.%N) - $start)" | bc -l)
  rm -rf "$B/out-$mode"
  $BIN batch --manifest "$B/$mode.toml" --out "$B/out-$mode" --jobs 2 | sed "s/^/  $mode batch: /"
  printf '  %s one map per process: %.2f maps/s\n' "$mode" "$old"
  # Stage seconds summed over the items, and each map against `meshgaze diffuse`'s.
  python3 - "$B" "$mode" <<'PY'
import csv, sys, numpy as np
b, mode = sys.argv[1], sys.argv[2]
rows = list(csv.DictReader(open(f"{b}/out-{mode}/index.csv")))
stages = ["load_s", "topology_s", "prepare_s", "maps_s", "write_s", "total_s"]
maps = sum(int(r["map_maps"]) for r in rows)
print("  %s stages (s, summed over items; maps run in parallel): " % mode
      + ", ".join("%s %.2f" % (s[:-2], sum(float(r[s]) for r in rows)) for s in stages)
      + ", per map %.3f" % (sum(float(r["maps_s"]) for r in rows) / maps))
worst = 0.0
for m in ["bunny", "dragon", "igea"]:
    z = np.load(f"{b}/out-{mode}/items/{m}.npz")
    for s in ["P01", "P02", "P03"]:
        ref = np.load(f"{b}/{m}-{s}-{mode}/vertex_saliency.npy").astype(np.float64)
        got = z[f"map/subjects/{s}"].astype(np.float64)
        worst = max(worst, np.abs(ref - got).max() / ref.max())
print("  %s: largest difference to meshgaze diffuse: %.3g of the peak (9 maps)" % (mode, worst))
assert worst <= 1e-5, worst
PY
done
fi

if [[ $CASES == *" peer "* ]] && [ -f "$MESHES/600k_900k/dragon_vrip.ply" ]; then
echo "== peer: sample (VCS, 22 x 2250 samples) on dragon_vrip, the release before, this one and trimesh + Embree"
OLD_BIN=${OLD_BIN:-$BIN}
PEER_PYTHON=${PEER_PYTHON:-python3}
m="$MESHES/600k_900k/dragon_vrip.ply"
P="$OUT/peer"
mkdir -p "$P"
$BIN simulate --mesh "$m" --seed 1 --force --out "$P/sim" >/dev/null
cargo build --release -q -p meshgaze-sampling --example cast_bench
target/release/examples/cast_bench "$m" "$P/sim/recording.csv" "$P/sim/scene.toml" --reps 1 --dump "$P/rays" >/dev/null
wall() { /usr/bin/time -f "%e" "$@" 2>&1 >/dev/null | tail -1; }
for round in $(seq "${ROUNDS:-3}"); do
  old=$(wall "$OLD_BIN" sample --mesh "$m" --gaze "$P/sim/recording.csv" --scene "$P/sim/scene.toml" --force --out "$P/old")
  new=$(wall "$BIN" sample --mesh "$m" --gaze "$P/sim/recording.csv" --scene "$P/sim/scene.toml" --force --out "$P/new")
  peer=$(wall "$PEER_PYTHON" scripts/peer_sample.py "$m" "$P/rays" "$P/peer")
  stages=$(python3 -c "import json,sys; t=json.load(open(sys.argv[1]))['timings_s']; print(', '.join('%s %.2f' % (k, v) for k, v in t.items() if k != 'rays_per_s'))" "$P/new/summary.json")
  echo "  round $round: before $old s, this $new s, peer $peer s; peer / this $(echo "$peer / $new" | bc -l | cut -c1-4), before / this $(echo "$old / $new" | bc -l | cut -c1-4) ($stages)"
done
for f in "$P"/new/*.npy "$P"/new/*.npz; do
  cmp -s "$f" "$P/old/$(basename "$f")" || echo "  $(basename "$f") differs from the release before"
done
fi

if [[ $CASES == *" predict "* ]]; then
echo "== predict: the classic predictors on the real meshes, then one training epoch per network"
for m in lt100k/stanford_bunny.ply 200k_300k/igea.ply 600k_900k/dragon_vrip.ply gt900k/igea_loop1.ply; do
  name=$(basename "$m" .ply)
  [ -f "$MESHES/$m" ] || continue
  for method in lee2005 curvature; do
    /usr/bin/time -f "  $name $method: wall %e s, peak RSS %M KB" \
      $BIN predict --mesh "$MESHES/$m" --method $method --force --out "$OUT/$name-$method" >/dev/null
  done
done
cargo build --release -q -p meshgaze-predict --example train_speed
for arch in pointnet dgcnn; do
  for width in 1 0.5; do
    target/release/examples/train_speed $arch $width 4 | sed "s/^/  /"
  done
done
fi
