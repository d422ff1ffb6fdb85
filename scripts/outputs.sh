#!/usr/bin/env bash
# Writes the array and mesh outputs of a fixed set of commands into DIR, so that two builds can be
# compared file by file (scripts/outputs.sh BIN_A a/ && scripts/outputs.sh BIN_B b/ &&
# scripts/outputs.sh --compare a/ b/). Uses ../shared/meshes when present.
set -euo pipefail
if [ "${1:-}" = "--compare" ]; then
  a=$2; b=$3; n=0; bad=0
  while IFS= read -r f; do
    n=$((n + 1))
    if ! cmp -s "$a/$f" "$b/$f"; then echo "differs: $f"; bad=$((bad + 1)); fi
  done < <(cd "$a" && find . -type f \( -name '*.npy' -o -name '*.npz' -o -name '*.ply' \) | sort)
  echo "$n files compared, $bad differ"
  [ "$bad" -eq 0 ]
  exit
fi
BIN=$(realpath "$1"); OUT=$2
SHARED=$(dirname "$(realpath "$0")")/../../shared/meshes
rm -rf "$OUT"; mkdir -p "$OUT"; cd "$OUT"
"$BIN" demo --out demo --observers 6 --duration 10 >/dev/null
[ -d "$SHARED" ] || { echo "no $SHARED: only the demo is written"; exit 0; }
MESHES=("$SHARED/lt100k/stanford_bunny.ply" "$SHARED/200k_300k/igea.ply")
for m in "${MESHES[@]}"; do
  n=$(basename "$m" .ply)
  [ -f "$m" ] || { echo "no mesh $m"; continue; }
  "$BIN" simulate --mesh "$m" --observers 4 --duration 8 --seed 3 --out "sim_$n" >/dev/null
  "$BIN" run --mesh "$m" --gaze "sim_$n/recording.csv" --scene "sim_$n/scene.toml" --compare --out "run_$n" >/dev/null
  "$BIN" sample --mesh "$m" --gaze "sim_$n/recording.csv" --scene "sim_$n/scene.toml" --out "hits_$n" >/dev/null
  for method in hcd euclidean direct; do
    "$BIN" diffuse --mesh "$m" --hits "hits_$n/face_hits.npy" --method $method --out "diffuse_${n}_$method" >/dev/null
  done
done
cat > dataset.toml <<TOML
[defaults]
scene = "sim_stanford_bunny/scene.toml"
per_subject_maps = true

[[pipeline]]

[[pipeline]]
name = "vcs_heat"
diffusion = { hcd_mode = "heat" }

[[pipeline]]
sampling = { strategy = "srs" }
diffusion = { method = "euclidean" }

[[item]]
name = "rec"
mesh = "$SHARED/lt100k/stanford_bunny.ply"
gaze = "sim_stanford_bunny/recording.csv"

[[item]]
name = "hits"
mesh = "$SHARED/lt100k/stanford_bunny.ply"
hits = "hits_stanford_bunny/face_hits_by_subject.npz"
TOML
"$BIN" batch --manifest dataset.toml --out batch >/dev/null
echo "outputs in $OUT: $(find . -type f | wc -l) files"
