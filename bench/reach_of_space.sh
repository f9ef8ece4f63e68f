#!/usr/bin/env bash
# bench/reach_of_space.sh: which tasks some robot of a design space solves, one search per task.
#
#   bench/reach_of_space.sh TASKS.json OUT_DIR [--time S] [--generations G] [--parallel P]
#                           [--space SPACE.yaml] [--mesh AIRWAY.stl] [--build-dir DIR] [--summary]
#
# For every task of TASKS.json, `cannula design --time S --seed 1 --jobs 1` on that task alone
# (default 60 s; with --generations G, at most G generations too, and --time 0 leaves G alone:
# the same design on any machine; P searches at a time, default the cores), then `cannula tasks
# --time 5 --seed 1` of the design found on its task, as bench/report plans every task. A task
# that no one-task search solves is evidence (not proof: the search is finite) that no robot of
# the space solves it; the tasks that some search solves bound from above what one design can
# solve of the file. Writes OUT_DIR/<id>/ (the task, the design, its JSON summary and its plan)
# and OUT_DIR/reach.jsonl, one line per task in file order: {"id", "search_solved",
# "furthest" (the furthest stage any design of its search reached, `cannula design --json`),
# "tasks_status", "tasks_reason" (of the plan, `cannula tasks`), "evaluations"}; a task out
# for any robot (its base or target outside the lumen) is refused by `cannula design` before the
# search: no design, tasks_status "no_design" and tasks_reason its screening stage. Prints the
# counts. --summary runs nothing and summarises an OUT_DIR written before. OUT_DIR holds patient
# data when TASKS.json does: keep it outside the repository.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
[[ $# -ge 2 ]] || { sed -n 2,19p "$0"; exit 2; }
TASKS="$1"; OUT="$2"; shift 2
TIME=60; GENERATIONS=0; PAR="$(nproc)"; SPACE=""; MESH=""; BUILD="$ROOT/build"; SUMMARY=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --time) TIME="$2"; shift 2 ;;
    --generations) GENERATIONS="$2"; shift 2 ;;
    --parallel) PAR="$2"; shift 2 ;;
    --space) SPACE="$2"; shift 2 ;;
    --mesh) MESH="$2"; shift 2 ;;
    --build-dir) BUILD="$2"; shift 2 ;;
    --summary) SUMMARY=1; shift ;;
    *) echo "reach_of_space: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
PY=/usr/bin/python3
mkdir -p "$OUT"
# One file per task, each with the file's other keys and its mesh made absolute.
"$PY" - "$TASKS" "$OUT" >"$OUT/.ids" <<'EOF' || exit 2
import json, os, sys
path, out = sys.argv[1], sys.argv[2]
doc = json.load(open(path))
if "mesh" in doc and not os.path.isabs(doc["mesh"]):
    doc["mesh"] = os.path.abspath(os.path.join(os.path.dirname(path), doc["mesh"]))
ids = [str(t["id"]) for t in doc["tasks"]]
for i in ids:
    if not i or "/" in i or i in (".", "..", ".ids", "reach.jsonl") or ids.count(i) > 1:
        sys.exit("reach_of_space: task id %r: expected a unique id usable as a folder name" % i)
for t in doc["tasks"]:
    os.makedirs(os.path.join(out, t["id"]), exist_ok=True)
    one = dict(doc)
    one["tasks"] = [t]
    with open(os.path.join(out, t["id"], "task.json"), "w") as f:
        json.dump(one, f, indent=1)
    print(t["id"])
EOF
mapfile -t IDS <"$OUT/.ids"
MESH_ARGS=()
[[ -n "$MESH" ]] && MESH_ARGS=(--mesh "$MESH")
SPACE_ARGS=()
[[ -n "$SPACE" ]] && SPACE_ARGS=(--space "$SPACE")
one() {
  local d="$OUT/$1"
  rm -rf "$d/design.yaml" "$d/design.json" "$d/plan"  # a rerun never reads an earlier result
  "$BUILD/cannula" design --tasks "$d/task.json" "${MESH_ARGS[@]}" "${SPACE_ARGS[@]}" \
    --out "$d/design.yaml" --time "$TIME" --generations "$GENERATIONS" --seed 1 --jobs 1 --json \
    >"$d/design.json" 2>"$d/design.log" || true
  if [[ -f "$d/design.yaml" ]]; then
    "$BUILD/cannula" tasks --tasks "$d/task.json" "${MESH_ARGS[@]}" --robot "$d/design.yaml" \
      --out-dir "$d/plan" --time 5 --seed 1 --jobs 1 >/dev/null 2>&1 || true
  fi
}
running=0
[[ $SUMMARY -eq 1 ]] && IDS_TO_RUN=() || IDS_TO_RUN=("${IDS[@]}")
for id in "${IDS_TO_RUN[@]}"; do
  one "$id" &
  running=$((running + 1))
  if [[ $running -ge $PAR ]]; then
    wait -n
    running=$((running - 1))
  fi
done
wait
"$PY" - "$OUT" "${IDS[@]}" <<'EOF'
import json, os, sys
out, ids = sys.argv[1], sys.argv[2:]
rows = []
for i in ids:
    d = os.path.join(out, i)
    row = {"id": i, "search_solved": False, "furthest": None, "tasks_status": "no_design",
           "tasks_reason": None, "evaluations": 0}
    try:
        s = json.load(open(os.path.join(d, "design.json")))
        # A task out for any robot is refused before the search (status invalid_input), with
        # its screening stage as furthest and no score.
        row["furthest"] = s["furthest"][0]["stage"]
        row["search_solved"] = s["score"]["solved"] >= 1
        row["evaluations"] = s["evaluations"]
    except (OSError, ValueError, KeyError):
        pass
    try:
        with open(os.path.join(d, "plan", "summary.jsonl")) as f:
            p = json.loads(f.readline())
        row["tasks_status"], row["tasks_reason"] = p["status"], p.get("reason")
    except (OSError, ValueError, KeyError):
        if row["furthest"] is not None and row["evaluations"] == 0:
            row["tasks_reason"] = row["furthest"]  # refused before the search: its stage
    rows.append(row)
with open(os.path.join(out, "reach.jsonl"), "w") as f:
    for r in rows:
        f.write(json.dumps(r) + "\n")
n = len(rows)
print("tasks: %d; solved by a one-task search: %d; its design's plan (cannula tasks, 5 s): %d"
      % (n, sum(r["search_solved"] for r in rows),
         sum(r["tasks_status"] == "solved" for r in rows)))
for r in rows:
    print("%s search_solved=%s furthest=%s tasks=%s (%s) evaluations=%d"
          % (r["id"], r["search_solved"], r["furthest"], r["tasks_status"], r["tasks_reason"],
             r["evaluations"]))
EOF
