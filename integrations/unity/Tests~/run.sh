#!/usr/bin/env bash
# Compiles the recorder's runtime sources against the UnityEngine stub with Mono's mcs and runs
# the scripted session into OUT_DIR: integrations/unity/Tests~/run.sh OUT_DIR
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="$1"
mkdir -p "$out"
mcs -nologo -warnaserror -langversion:7 -out:"$out/SessionTest.exe" \
  "$here/UnityEngineStub.cs" "$here/SessionTest.cs" \
  $(find "$here/../Runtime" -name '*.cs' | sort)
mono "$out/SessionTest.exe" "$out/session"
