#!/usr/bin/env python3
"""Makes planning tasks at sites and base depths that a Med-MPD style task file does not have.

    bench/heldout_tasks.py TASKS.json CENTRELINE.json OUT.json [--sites 4] [--depths 45,75]
                           [--within MM] [--spacing MM] [--exclude OTHER.json ...]
                           [--file-site-depths 45,75]

For checking that a robot designed on TASKS.json (`cannula design`) generalises to other targets
in the same lungs. The rules follow the data's own task construction, so the new tasks are of the
same kind:

- Sites: centreline nodes with a lumen radius of at least 1.2 mm whose distance to the trachea
  root along the centreline lies within the range of the task file's sites (so as deep in the
  tree), at least 10 mm (straight line; --spacing MM) from every site of the task file, of each
  --exclude file and from each other (with --within MM also at most MM from the nearest site of
  the task file: targets near the ones designed for, in the same region of the lung; without it
  anywhere in the tree). bench/report makes the secondary tasks of its designs (`cannula design
  --secondary-tasks`) with --exclude of its two held-out files, so no held-out site is trained on.
  They are taken greedily: first the deepest candidate, then each time the candidate farthest
  from the sites taken (deterministic; ties by node id).
- Target: the site node itself (the file's targets lie within 1 mm of their sites, moved towards
  the airway wall; here the target is on the centreline).
- Bases: for each depth L of --depths (default 45 and 75 mm, between the file's 30/60/90 mm), the
  first node of the path from the site towards the root at centreline arclength >= L from the
  site, moved rootward node by node until the radius is at least 2 mm there and at every node on
  to the root (a bronchoscope must get there). A base that coincides with a shorter depth's base
  is dropped. The base frame: origin at the node, z the path tangent towards the site (from the
  path point 2.5 mm rootward to the one 2.5 mm siteward), x = RAS +x made orthogonal to z
  (Gram-Schmidt; RAS +y when |z . x| > 0.9), y = z x x.

- With --file-site-depths L1,L2,..., tasks at the task file's own sites follow the new sites'
  tasks (after them in OUT): for each distinct site node of the file (the node nearest each
  task's `site`, in the file's order), a base at each of those depths by the rules above, the
  target on the node, ids `PATIENT_fsiteK_Lmm`. These are not other targets (the sites are
  trained on); they are for training: `cannula design --secondary-tasks` with the file's sites
  reached from other bases (bench/README.md, "a fifteenth time").

OUT.json has the layout `cannula tasks` and `cannula design` read (`units` mm, `mesh` made
absolute, tasks with `id`, `base_pose`, `target`, plus `site`, `difficulty_level_mm` and
`centreline_arclength_mm` for the record). Keep OUT outside the repository when the lungs are
patient data.
"""
import argparse
import heapq
import json
import math
import os


def unit(v):
    n = math.sqrt(sum(x * x for x in v))
    return [x / n for x in v]


def sub(a, b):
    return [x - y for x, y in zip(a, b)]


def dist(a, b):
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))


def point_at(path_xyz, path_s, s):
    """The point at arclength s (from the site) along the polyline."""
    s = min(max(s, path_s[0]), path_s[-1])
    for k in range(1, len(path_s)):
        if path_s[k] >= s:
            t = 0.0 if path_s[k] == path_s[k - 1] else (s - path_s[k - 1]) / (path_s[k] - path_s[k - 1])
            return [a + t * (b - a) for a, b in zip(path_xyz[k - 1], path_xyz[k])]
    return path_xyz[-1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("tasks")
    ap.add_argument("centreline")
    ap.add_argument("out")
    ap.add_argument("--sites", type=int, default=4)
    ap.add_argument("--depths", default="45,75")
    ap.add_argument("--within", type=float, default=math.inf)
    ap.add_argument("--spacing", type=float, default=10.0,
                    help="least distance (mm) of a new site from the others and the file's")
    ap.add_argument("--exclude", action="append", default=[],
                    help="a task file whose sites the new sites keep --spacing away from (repeatable)")
    ap.add_argument("--file-site-depths", default="",
                    help="also tasks at the task file's own sites, with bases at these depths (mm)")
    a = ap.parse_args()
    doc = json.load(open(a.tasks))
    cl = json.load(open(a.centreline))
    nodes = cl["nodes"]
    depths = [float(x) for x in a.depths.split(",") if x]
    file_site_depths = [float(x) for x in a.file_site_depths.split(",") if x]

    # Shortest-path distances and parents towards the root (the file's own `parent` tree).
    root = cl["root"]
    adj = {}
    for e in cl["edges"]:
        adj.setdefault(e[0], []).append((e[1], e[2]))
        adj.setdefault(e[1], []).append((e[0], e[2]))
    d_root = {root: 0.0}
    parent = {root: -1}
    heap = [(0.0, root)]
    while heap:
        d, n = heapq.heappop(heap)
        if d > d_root[n]:
            continue
        for m, w in adj.get(n, []):
            if d + w < d_root.get(m, math.inf):
                d_root[m] = d + w
                parent[m] = n
                heapq.heappush(heap, (d + w, m))

    def path_to_root(n):
        out = []
        while n != -1:
            out.append(n)
            n = parent[n]
        return out

    # The smallest radius from each node to the root (for the 2 mm bronchoscope rule).
    min_to_root = {}
    for n in sorted(d_root, key=lambda k: d_root[k]):
        p = parent[n]
        r = nodes[n]["radius"]
        min_to_root[n] = r if p == -1 else min(r, min_to_root[p])

    file_sites = [t["site"] for t in doc["tasks"]]
    excluded = [t["site"] for f in a.exclude for t in json.load(open(f))["tasks"]]
    site_nodes = []
    for s in file_sites:
        site_nodes.append(min(range(len(nodes)), key=lambda k: dist(nodes[k]["xyz"], s)))
    lo = min(d_root[k] for k in site_nodes)
    hi = max(d_root[k] for k in site_nodes)
    candidates = [
        k for k in d_root
        if nodes[k]["radius"] >= 1.2 and lo <= d_root[k] <= hi
        and all(dist(nodes[k]["xyz"], s) >= a.spacing for s in file_sites + excluded)
        and min(dist(nodes[k]["xyz"], s) for s in file_sites) <= a.within
    ]
    chosen = []
    while candidates and len(chosen) < a.sites:
        if not chosen:
            pick = max(candidates, key=lambda k: (d_root[k], -k))
        else:
            pick = max(candidates,
                       key=lambda k: (min(dist(nodes[k]["xyz"], nodes[c]["xyz"]) for c in chosen), -k))
            if min(dist(nodes[pick]["xyz"], nodes[c]["xyz"]) for c in chosen) < a.spacing:
                break
        chosen.append(pick)
        candidates = [k for k in candidates if dist(nodes[k]["xyz"], nodes[pick]["xyz"]) >= a.spacing]

    patient = doc.get("patient", os.path.splitext(os.path.basename(a.tasks))[0])
    tasks = []
    file_nodes = []
    for k in site_nodes:
        if k not in file_nodes:
            file_nodes.append(k)
    for i, site, site_depths, name in (
            [(i, k, depths, "site") for i, k in enumerate(chosen)] +
            [(i, k, file_site_depths, "fsite") for i, k in enumerate(file_nodes)]):
        path = path_to_root(site)  # site first
        xyz = [nodes[k]["xyz"] for k in path]
        s = [0.0]
        for k in range(1, len(xyz)):
            s.append(s[-1] + dist(xyz[k - 1], xyz[k]))
        previous = None
        for depth in site_depths:
            j = next((k for k in range(len(s)) if s[k] >= depth), None)
            if j is None:
                continue
            while j < len(path) - 1 and min_to_root[path[j]] < 2.0:
                j += 1
            if j == previous:
                continue
            previous = j
            origin = xyz[j]
            z = unit(sub(point_at(xyz, s, s[j] - 2.5), point_at(xyz, s, s[j] + 2.5)))
            ref = [1.0, 0.0, 0.0] if abs(z[0]) <= 0.9 else [0.0, 1.0, 0.0]
            dot = sum(p * q for p, q in zip(ref, z))
            x = unit([r - dot * q for r, q in zip(ref, z)])
            y = [z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]]
            pose = [[x[r], y[r], z[r], origin[r]] for r in range(3)] + [[0.0, 0.0, 0.0, 1.0]]
            tasks.append({
                "id": "%s_%s%d_%dmm" % (patient, name, i + 1, int(round(depth))),
                "difficulty_level_mm": depth,
                "base_pose": [[round(v, 6) for v in row] for row in pose],
                "target": [round(v, 3) for v in nodes[site]["xyz"]],
                "site": nodes[site]["xyz"],
                "centreline_arclength_mm": round(s[j], 3),
            })
    out = {k: v for k, v in doc.items() if k not in ("tasks", "skipped")}
    if "mesh" in out and not os.path.isabs(out["mesh"]):
        out["mesh"] = os.path.abspath(os.path.join(os.path.dirname(a.tasks), out["mesh"]))
    out["tasks"] = tasks
    with open(a.out, "w") as f:
        json.dump(out, f, indent=1)
    # Sites that kept at least one task (a file site whose every depth was dropped does not count).
    sites = {t["id"].rsplit("_", 1)[0] for t in tasks}
    print("%s: %d tasks at %d sites" % (a.out, len(tasks), len(sites)))


if __name__ == "__main__":
    main()
