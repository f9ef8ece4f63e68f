#!/usr/bin/env python3
"""Splits a Med-MPD style task file by start pose, for checking a design on sites it never saw.

    bench/split_tasks.py TASKS.json OUT_DIR [--design-poses 1,2,3]

Writes OUT_DIR/design.json (the tasks whose `start_pose_index` is in --design-poses) and
OUT_DIR/held_out.json (the others), each with the file's other keys and its `mesh` made absolute,
so `cannula design --tasks OUT_DIR/design.json` and `cannula tasks --tasks OUT_DIR/held_out.json`
find the airway. Keep OUT_DIR outside the repository when the tasks come from patient data.
"""
import argparse
import json
import os


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("tasks")
    ap.add_argument("out_dir")
    ap.add_argument("--design-poses", default="1,2,3")
    a = ap.parse_args()
    poses = {int(p) for p in a.design_poses.split(",") if p}
    doc = json.load(open(a.tasks))
    if "mesh" in doc and not os.path.isabs(doc["mesh"]):
        doc["mesh"] = os.path.abspath(os.path.join(os.path.dirname(a.tasks), doc["mesh"]))
    os.makedirs(a.out_dir, exist_ok=True)
    for name, keep in (("design", True), ("held_out", False)):
        part = dict(doc)
        part["tasks"] = [t for t in doc["tasks"] if (t.get("start_pose_index") in poses) == keep]
        with open(os.path.join(a.out_dir, name + ".json"), "w") as f:
            json.dump(part, f, indent=1)
        print("%s: %d tasks" % (os.path.join(a.out_dir, name + ".json"), len(part["tasks"])))


if __name__ == "__main__":
    main()
