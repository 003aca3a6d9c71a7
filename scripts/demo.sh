#!/usr/bin/env bash
# `make demo`: the gateway's main job end to end on the embedded SQLite default.
#   1. tasking intake: ingest the sample ATO and ACO (and an ACO change) into a fresh database
#   2. mission plans: draft a plan for a sample mission, deconflict it against the ACO, submit,
#      approve (a different user) and export it as CRD, KML, GeoJSON and a PNG map
# Everything it writes goes to $DEMO_OUT (default demo-out/).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${DEMO_OUT:-demo-out}
rm -rf "$OUT"
mkdir -p "$OUT"
export GATEWAY_DB_URL="sqlite:///$PWD/$OUT/gateway.db"
step() { printf '\n== %s\n' "$*"; }

step "1. Tasking intake: ingest ADatP-3 ATO and ACO messages"
gateway ingest examples/demo_ato.txt examples/demo_aco.txt examples/demo_aco_chg.txt
gateway missions list
gateway airspaces list
gateway missions list --json > "$OUT/missions.json"
gateway airspaces list --json > "$OUT/airspaces.json"

step "2. Mission plan: draft from ATO mission UA102, deconflict, approve, export"
# KINS (the departure and recovery airfield) has no position in the tasking: give it.
gateway plan from-mission UA102 --place KINS=36.5872,-115.6733 --user planner
gateway plan check 1 || true   # exit 1 means blocking conflicts: shown, then approval decides
gateway plan submit 1 --user planner
gateway plan approve 1 --user approver --reason "demo: conflicts reviewed"
for fmt in crd kml geojson png; do
  gateway plan export 1 --format "$fmt" -o "$OUT/plan_UA102.$fmt"
done

step "Done: outputs in $OUT/"
ls -l "$OUT"
