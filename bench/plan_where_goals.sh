#!/usr/bin/env bash
# bench/plan_where_goals.sh: planning where valid goal configurations exist, over seeds.
#
#   bench/plan_where_goals.sh REAL_DIR OUT_DIR [--seeds N] [--build-dir DIR] [--airways DIR]
#
# REAL_DIR is the real/ folder of a `bench/report --only real-airways --designs --keep-csv K`
# run (K/real). For each run there (shipped, design, and their _heldout and _nearby targets) and
# each patient, the tasks whose seed-1 goal search found at least one valid goal configuration
# (`goal_states` > 0 in its summary.jsonl) are written to OUT_DIR and planned again with
# `cannula tasks --time 5 --seed S --jobs 2` for S = 1..N (default 10), with the shipped robot or
# the patient's design. Prints per run: queries solved, median, p95 (nearest rank) and max time of
# the solved ones, and the tasks that failed. OUT_DIR holds patient data: keep it outside the
# repository.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
[[ $# -ge 2 ]] || { sed -n 2,14p "$0"; exit 2; }
REAL="$1"; OUT="$2"; shift 2
SEEDS=10; BUILD="$ROOT/build"; AIRWAYS="$ROOT/../shared/data/airways"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --seeds) SEEDS="$2"; shift 2 ;;
    --build-dir) BUILD="$2"; shift 2 ;;
    --airways) AIRWAYS="$2"; shift 2 ;;
    *) echo "plan_where_goals: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
PY=/usr/bin/python3
mkdir -p "$OUT"
LABELS=(shipped design shipped_heldout design_heldout shipped_nearby design_nearby)
for label in "${LABELS[@]}"; do
  for summary in "$REAL/$label"/patient*/summary.jsonl; do
    [[ -e "$summary" ]] || continue
    pat="$(basename "$(dirname "$summary")")"
    case "$label" in
      shipped*) robot="$ROOT/environments/robots/bronchial.yaml" ;;
      *) robot="$REAL/design/$pat.yaml" ;;
    esac
    case "$label" in
      *_heldout) tasks="$REAL/heldout_tasks/$pat.json" ;;
      *_nearby) tasks="$REAL/nearby_tasks/$pat.json" ;;
      *) tasks="$AIRWAYS/medmpd/$pat/tasks.json" ;;
    esac
    subset="$OUT/${label}_$pat.tasks.json"
    n="$("$PY" - "$summary" "$tasks" "$subset" <<'PYEOF'
import json, os, sys
ids = {r["id"] for r in map(json.loads, open(sys.argv[1])) if (r.get("goal_states") or 0) > 0}
doc = json.load(open(sys.argv[2]))
if "mesh" in doc and not os.path.isabs(doc["mesh"]):
    doc["mesh"] = os.path.abspath(os.path.join(os.path.dirname(sys.argv[2]), doc["mesh"]))
doc["tasks"] = [t for t in doc["tasks"] if t["id"] in ids]
json.dump(doc, open(sys.argv[3], "w"))
print(len(doc["tasks"]))
PYEOF
)"
    [[ "$n" -gt 0 ]] || continue
    for seed in $(seq 1 "$SEEDS"); do
      "$BUILD/cannula" tasks --tasks "$subset" --robot "$robot" --out-dir "$OUT/${label}_${pat}_s$seed" \
        --time 5 --seed "$seed" --jobs 2 --quiet >/dev/null 2>&1 || true
    done
  done
done
"$PY" - "$ROOT/bench" "$OUT" "${LABELS[@]}" <<'PYEOF'
import csv, glob, os, sys
sys.path.insert(0, sys.argv[1])
from report_plots import median, p95  # the report's own statistics
out = sys.argv[2]
for label in sys.argv[3:]:
    rows = []
    for d in sorted(glob.glob(os.path.join(out, label + "_patient*_s*"))):
        rows += list(csv.DictReader(open(os.path.join(d, "summary.csv"))))
    if not rows:
        continue
    t = sorted(float(r["plan_time_s"]) for r in rows if r["status"] == "solved")
    fails = {}
    for r in rows:
        if r["status"] != "solved":
            fails[r["id"]] = fails.get(r["id"], 0) + 1
    if t:
        print("%s: %d / %d solved (%.1f %%), median %.3f s, p95 %.3f s, max %.3f s" % (
            label, len(t), len(rows), 100.0 * len(t) / len(rows), median(t), p95(t), t[-1]))
    else:
        print("%s: 0 / %d solved" % (label, len(rows)))
    print("   failed queries per task:", fails)
PYEOF
