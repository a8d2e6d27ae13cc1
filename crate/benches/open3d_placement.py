#!/usr/bin/env python3
"""Open3D's global registration on the placement cases of `make bench` (issue 17).

Reads bench-output/placement/cases.json (written by `cargo bench --bench pipeline`,
crate/benches/placement_rate.rs: the test's generated cases, CAD as STL, scan as PLY, the truth
pose and the weld points) and places each CAD on its scan with Open3D 0.20:

- FPFH + RANSAC (registration_ransac_based_on_feature_matching) and FGR
  (registration_fgr_based_on_feature_matching), each followed by Open3D's point-to-plane ICP;
- source = the scan (partial, robot frame), target = the CAD sampled uniformly (100k points, the
  triangles' normals), so the pose found is cad_from_robot and its fitness is the share of scan
  points matched, as weldpath's; the ICP on every third scan point (ICP_STRIDE);
- "tutorial": the settings of Open3D's global registration tutorial (voxel downsampling, normals
  at 2 voxels / 30 neighbours, FPFH at 5 voxels / 100 neighbours, RANSAC with mutual filter,
  distance 1.5 voxels, point-to-point, 3 points, edge-length 0.9 and distance checkers,
  100000 iterations at 0.999; FGR at 0.5 voxel; ICP point-to-plane at 0.4 voxel), the voxel
  scaled to these parts: 5 mm (the tutorial's 5 cm on room-sized scenes is about 1/60 of the
  scene; these parts are 240-250 mm);
- "tuned": the best of a small grid (SEARCH: voxel 3, 5 or 8 mm x FPFH radius 5 or 10 voxels,
  with a two-stage ICP, 0.4 voxel then 0.5 mm, 100 iterations each) picked on the search cases
  (seed 1 of every part and scanner model: 4 cases; the most right, ties to the faster), then
  run on all the cases.

A case is right when every weld point, moved by the found robot_from_cad, is within right_mm
(0.1 mm) of the truth (weldpath's cases are judged after its whole chain, which also moves each
weld point onto the scan along its approach; Open3D has no such step: its pose is judged). Open3D
always returns a pose, so each case is right or wrong; a wrong one with a fitness above 0.9 is
counted apart (it looks as good as a right one). Deterministic: Open3D's random seed is fixed.

Results: bench-output/placement/open3d.json. Options: --quick (the tutorial settings only, no
search), --cases N (the first N cases).
"""

import argparse
import json
import os
import time

import numpy as np
import open3d as o3d

REG = o3d.pipelines.registration
HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))

TUTORIAL = {
    "voxel": 5.0, "normal": 2.0, "feature": 5.0, "mutual": True, "ransac_dist": 1.5,
    "fgr_dist": 0.5, "icp": [0.4], "icp_mm": [], "icp_iterations": 30,
}
# The grid searched for the tuned settings (voxel in mm; radii and distances in voxels).
SEARCH = [
    {"voxel": v, "normal": 2.0, "feature": f, "mutual": True, "ransac_dist": 1.5, "fgr_dist": 0.5,
     "icp": [0.4], "icp_mm": [0.5], "icp_iterations": 100}
    for v in (3.0, 5.0, 8.0)
    for f in (5.0, 10.0)
]
CAD_SAMPLES = 100_000
# ICP runs on every ICP_STRIDE-th scan point (weldpath's ICP also works on a subset).
ICP_STRIDE = 3


def cad_cloud(path):
    mesh = o3d.io.read_triangle_mesh(path)
    mesh.compute_triangle_normals()
    o3d.utility.random.seed(17)
    return mesh.sample_points_uniformly(number_of_points=CAD_SAMPLES, use_triangle_normal=True)


def scan_cloud(path):
    pcd = o3d.io.read_point_cloud(path)
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(16))
    return pcd


def features(pcd, s):
    voxel = s["voxel"]
    down = pcd.voxel_down_sample(voxel)
    down.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=voxel * s["normal"], max_nn=30))
    fpfh = REG.compute_fpfh_feature(down, o3d.geometry.KDTreeSearchParamHybrid(radius=voxel * s["feature"], max_nn=100))
    return down, fpfh


def global_pose(method, src, tgt, s):
    voxel = s["voxel"]
    (sd, sf), (td, tf) = src, tgt
    o3d.utility.random.seed(17)
    if method == "ransac":
        d = voxel * s["ransac_dist"]
        r = REG.registration_ransac_based_on_feature_matching(
            sd, td, sf, tf, s["mutual"], d, REG.TransformationEstimationPointToPoint(False), 3,
            [REG.CorrespondenceCheckerBasedOnEdgeLength(0.9), REG.CorrespondenceCheckerBasedOnDistance(d)],
            REG.RANSACConvergenceCriteria(100000, 0.999))
    else:
        r = REG.registration_fgr_based_on_feature_matching(
            sd, td, sf, tf, REG.FastGlobalRegistrationOption(maximum_correspondence_distance=voxel * s["fgr_dist"]))
    return r.transformation


def refine(scan, cad, pose, s):
    r = None
    scan = scan.uniform_down_sample(ICP_STRIDE)
    for d in [s["voxel"] * k for k in s["icp"]] + list(s["icp_mm"]):
        r = REG.registration_icp(scan, cad, d, pose, REG.TransformationEstimationPointToPlane(),
                                 REG.ICPConvergenceCriteria(1e-6, 1e-6, s["icp_iterations"]))
        pose = r.transformation
    return pose, r.fitness, r.inlier_rmse


def judge(case, cad_from_robot):
    robot_from_cad = np.linalg.inv(cad_from_robot)
    w = np.asarray(case["weld_points_cad"], float)
    placed = (robot_from_cad[:3, :3] @ w.T).T + robot_from_cad[:3, 3]
    return float(np.max(np.linalg.norm(placed - np.asarray(case["truth_weld_points"], float), axis=1)))


FEATURES = {}


def cached_features(name, pcd, s):
    """The downsampled cloud and its FPFH features, computed once per cloud and setting; with
    the seconds they took (added to each run's time, as if computed afresh)."""
    key = name, s["voxel"], s["normal"], s["feature"]
    if key not in FEATURES:
        t = time.perf_counter()
        f = features(pcd, s)
        FEATURES[key] = f, time.perf_counter() - t
    return FEATURES[key]


def run_case(case, clouds, method, s):
    scan, cad = clouds
    src, src_s = cached_features(case["name"], scan, s)
    tgt, tgt_s = cached_features(case["cad"], cad, s)
    t = time.perf_counter()
    pose = global_pose(method, src, tgt, s)
    pose, fitness, rmse = refine(scan, cad, pose, s)
    seconds = time.perf_counter() - t + src_s + tgt_s
    mm = judge(case, pose)
    return {"name": case["name"], "right": mm <= case["right_mm"], "weld_mm": round(mm, 4),
            "fitness": round(fitness, 4), "rmse_mm": round(rmse, 4), "s": round(seconds, 3)}


def tally(results):
    right = sum(r["right"] for r in results)
    wrong = [r for r in results if not r["right"]]
    by_part = {}
    for part in ("tjoint", "bracket", "openbox"):
        of = [r for r in results if r["name"].startswith(part)]
        by_part[part] = {"cases": len(of), "right": sum(r["right"] for r in of)}
    return {"cases": len(results), "right": right, "wrong": len(wrong),
            "wrong_fitness_over_0.9": sum(r["fitness"] > 0.9 for r in wrong), "by_part": by_part,
            "median_s": float(np.median([r["s"] for r in results])) if results else None}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dir", default=os.path.join(ROOT, "bench-output", "placement"))
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--cases", type=int, default=None)
    args = parser.parse_args()
    started = time.perf_counter()
    with open(os.path.join(args.dir, "cases.json")) as f:
        cases = json.load(f)["cases"]
    if args.cases:
        cases = cases[: args.cases]
    cads = {}
    loaded = {}
    for c in cases:
        if c["cad"] not in cads:
            cads[c["cad"]] = cad_cloud(os.path.join(args.dir, c["cad"]))
        loaded[c["name"]] = (scan_cloud(os.path.join(args.dir, c["scan"])), cads[c["cad"]])
    out = {"open3d_version": o3d.__version__, "threads": os.environ.get("OMP_NUM_THREADS"),
           "cad_samples": CAD_SAMPLES, "tutorial": TUTORIAL, "search_grid": SEARCH, "results": {}, "tally": {}}
    runs = {}
    for method in ("ransac", "fgr"):
        key = f"{method}_tutorial"
        runs[key] = [run_case(c, loaded[c["name"]], method, TUTORIAL) for c in cases]
        print(f"{key}: {tally(runs[key])}", flush=True)
    if not args.quick:
        search_cases = [c for c in cases if c["seed"] == 1]
        out["search_cases"] = [c["name"] for c in search_cases]
        out["search"] = {}
        for method in ("ransac", "fgr"):
            scored = []
            for k, s in enumerate(SEARCH):
                rs = [run_case(c, loaded[c["name"]], method, s) for c in search_cases]
                right = sum(r["right"] for r in rs)
                scored.append({"setting": k, "right": right, "of": len(rs),
                               "median_s": float(np.median([r["s"] for r in rs]))})
                print(f"search {method} {s}: {right} of {len(rs)} right", flush=True)
            # The most right; ties to the faster.
            best = max(scored, key=lambda x: (x["right"], -x["median_s"]))
            out["search"][method] = scored
            out[f"{method}_tuned_setting"] = SEARCH[best["setting"]]
            key = f"{method}_tuned"
            runs[key] = [run_case(c, loaded[c["name"]], method, SEARCH[best["setting"]])
                         for c in cases]
            print(f"{key} ({SEARCH[best['setting']]}): {tally(runs[key])}", flush=True)
    for key, rs in runs.items():
        out["results"][key] = rs
        out["tally"][key] = tally(rs)
    out["total_s"] = round(time.perf_counter() - started, 1)
    with open(os.path.join(args.dir, "open3d.json"), "w") as f:
        json.dump(out, f, indent=1)
    print(f"wrote {os.path.join(args.dir, 'open3d.json')}")


if __name__ == "__main__":
    main()
