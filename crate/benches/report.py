#!/usr/bin/env python3
"""The report of `make bench`: merges the native, Open3D (1 and 2 threads) and, when present,
wasm results, prints the side-by-side table, checks the issue's targets, and writes
bench-output/results.json, bench-output/time_vs_size.svg and the figures section of
BENCHMARKS.md (between its `<!-- results:begin -->` and `<!-- results:end -->` markers).

Standard library only. Speed-up = Open3D's median / weldpath's median (above 1: weldpath is
faster). bench-output/wasm.json, when the browser run wrote it, has the native case keys:
{"cases": {"icp_p2pl_100k": {"median_ms": ...}, ...}}. bench-output/app.json, when
crate/benches/app_bench.mjs wrote it, has the app's Register to verdict beside the CLI's plan of
the same job: {"stages": [{"stage", "cli_ms", "app_ms"}, ...], "difference": {...}, ...}.
"""

import argparse
import datetime
import gzip
import json
import math
import os
import platform
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))

BEGIN = "<!-- results:begin -->"
END = "<!-- results:end -->"
PARTIAL_BEGIN = "<!-- partial:begin -->"
PARTIAL_END = "<!-- partial:end -->"


def load(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def num(v):
    return v if isinstance(v, (int, float)) and not (isinstance(v, float) and math.isnan(v)) else None


def fmt_ms(v):
    v = num(v)
    if v is None:
        return "–"
    if v < 0.1:
        return f"{v * 1000:.1f} µs"
    if v < 10:
        return f"{v:.2f}"
    if v < 1000:
        return f"{v:.1f}"
    return f"{v:,.0f}"


def fmt_t(v):
    """A time with its unit."""
    text = fmt_ms(v)
    return text if text.endswith("µs") or text == "–" else text + " ms"


def fmt_x(v):
    v = num(v)
    return "–" if v is None else f"{v:.2f}x"


def ratio(other, ours):
    other, ours = num(other), num(ours)
    if other is None or ours is None or ours <= 0:
        return None
    return other / ours


class Results:
    def __init__(self, out):
        self.out = out
        self.native = load(os.path.join(out, "native.json")) or {"cases": {}}
        self.o1 = load(os.path.join(out, "open3d_1t.json")) or {"cases": {}}
        self.o2 = load(os.path.join(out, "open3d_2t.json")) or {"cases": {}}
        self.wasm = load(os.path.join(out, "wasm.json"))
        self.app = load(os.path.join(out, "app.json"))
        self.step = load(os.path.join(out, "step.json"))
        self.manifest = load(os.path.join(out, "cases", "cases.json")) or {}

    def absorb(self, other):
        """`other`'s figures over ours (a partial run's keys; `--partial` merges its DIRs)."""
        self.native["cases"].update(other.native.get("cases", {}))
        if other.wasm:
            if self.wasm:
                self.wasm["cases"].update(other.wasm.get("cases", {}))
            else:
                self.wasm = {**other.wasm, "cases": dict(other.wasm.get("cases", {}))}
        if other.step:
            self.step = {**(self.step or {}), **other.step}
        self.app = other.app or self.app
        for key in ("icp", "scans", "pcd"):
            if other.manifest.get(key) and not self.manifest.get(key):
                self.manifest[key] = other.manifest[key]

    def n(self, key):
        return self.native["cases"].get(key) or {}

    def o(self, threads, key):
        return ((self.o1 if threads == 1 else self.o2)["cases"]).get(key) or {}

    def w(self, key):
        if not self.wasm:
            return {}
        return self.wasm.get("cases", {}).get(key) or {}

    def suffixes(self, group):
        return [e["suffix"] for e in self.manifest.get("icp", []) if e.get("group") == group]

    def scan_points(self, suffix):
        for e in self.manifest.get("icp", []):
            if e["suffix"] == suffix:
                return e["scan_points"]
        return None


def err(case):
    r, t, c = (num(case.get(k)) for k in ("rot_err_deg", "trans_err_mm", "corner_err_mm"))
    if r is None:
        return "–"
    return f"{r:.4f}° {t:.4f} {c:.4f}"


def icp_cell(case):
    m = num(case.get("median_ms"))
    its = case.get("iterations")
    per = num(case.get("per_iter_ms"))
    if m is None and per is not None:
        return f"> {fmt_ms(case.get('measured_ms'))} (stopped at {its} it., {fmt_ms(per)}/it.)"
    if m is None:
        return "–"
    return f"{fmt_ms(m)} ({its} it., {fmt_ms(per)}/it.)"


# ---------------------------------------------------------------------------------------------
# Tables (rows of cells; the first row is the header)


def stage_rows(res):
    """Non-ICP stages: ours vs Open3D where it has the stage, and wasm when present."""
    rows = [["stage", "case", "weldpath ms", "Open3D 1t ms", "Open3D 2t ms", "speed-up 1t", "speed-up 2t", "wasm ms", "wasm/native", "peak MB", "notes"]]
    sizes = [s for s in ("20k", "100k", "1m") if res.n(f"parse_ply_{s}")]
    items = [
        ("parse binary STL", "parse_stl_coarse", "coarse T-joint"),
        ("parse binary STL", "parse_stl_fine", "1M triangles"),
    ]
    items += [("parse binary PLY", f"parse_ply_{s}", f"scan {s}") for s in sizes]
    items += [("parse binary PCD", f"parse_pcd_{s}", f"scan {s}") for s in sizes if res.n(f"parse_pcd_{s}")]
    items += [("parse E57 (doubles)", f"parse_e57_{s}", f"scan {s}") for s in sizes if res.n(f"parse_e57_{s}")]
    items += [("parse E57", "parse_e57_bunny_double", "bunnyDouble.e57 (30,571 points)")]
    items += [("parse E57", "parse_e57_bunny_int19", "bunnyInt19.e57 (19-bit integers)")]
    items += [("parse ASCII PLY", "parse_ply_ascii_bun000", "bun000.ply (m)")]
    items += [("index build: BVH", "index_bvh_fine", "1M triangles")]
    items += [("index build: k-d tree", f"index_kd_{s}", f"scan {s}") for s in sizes]
    items += [
        ("pick (ray to CAD)", "pick_fine", "1M triangles"),
        ("render depth (CPU)", "render_coarse", "1024x768"),
        ("render depth (CPU)", "render_fine", "1M triangles, 1024x768"),
        ("visibility", "visibility_1m", "1M samples vs depth buffer"),
        ("visible CAD (plan)", "visible_cad_fine", "20k visible samples"),
    ]
    items += [("scan prep", f"scan_load_{s}", f"scan {s}") for s in sizes]
    items += [("translation", f"translate_{s}", f"5 points, scan {s}") for s in sizes]
    for cad in ("coarse", "fine"):
        items += [("plan (files to verdict)", f"plan_{cad}_{s}", f"{cad} CAD, scan {s}") for s in sizes]
    items += [
        ("seam finder build", "seam_finder_fine", "1M triangles"),
        ("seam follow (edge + sampling)", "seam_follow_fine", "2,001 points at 0.1 mm, 1M triangles"),
    ]
    items += [("seam fits", f"seam_fit_{s}", f"2,001 points, scan {s}") for s in ("20k", "100k", "1m")]
    items += [("plan of a seam job (files to verdict)", f"plan_seams_fine_{s}", f"2,000 seam points, fine CAD, scan {s}")
              for s in ("20k", "100k", "1m")]
    items += [
        ("automatic placement (no pose)", "place_1m", "100k-point scan, 1M-triangle CAD, pose uniform over SO(3)"),
        ("robot programs", "programs_2000", "5 languages, 2,000 points"),
        ("robot IK + configuration", "robot_ik_10k_abb_irb2600", "10,002 targets, ABB IRB 2600 (OPW)"),
        ("robot IK + configuration", "robot_ik_10k_ur10e", "10,002 targets, UR10e"),
        ("stripe image to patch", "scanner_reconstruct_1280x1024", "1280x1024 decoded image"),
        ("stripe image to patch", "scanner_png_1280x1024", "1280x1024 PNG bytes (decode + reconstruct)"),
    ]
    for stage, key, case in items:
        n = res.n(key)
        if not n:
            continue
        okey = key.replace("scan_load_", "normals_")
        o1, o2, w = res.o(1, okey), res.o(2, okey), res.w(key)
        notes = []
        if key.startswith("parse_stl") and o1.get("dedup_ms") is not None:
            notes.append(f"Open3D keeps the soup ({o1.get('vertices'):,} vertices); its merge +{fmt_t(o1['dedup_ms'])}")
        if key.startswith("parse_stl"):
            notes.append(f"ours welds to {n.get('vertices', 0):,} vertices")
        if key.startswith("scan_load"):
            notes.append(f"ours: voxel to {n.get('working_points', 0):,}, k-d, PCA normals; Open3D: normals KNN 16")
        if key.startswith("plan_seams_"):
            for side, c in (("", n), ("wasm ", w)):
                st = c.get("steps") or {}
                if st:
                    notes.append(f"{side}steps: CAD " + fmt_t(st.get("read_parse_index_cad_ms")) + ", scan "
                                 + fmt_t(st.get("read_parse_prepare_scan_ms")) + ", tag seams+render+visible "
                                 + fmt_t(st.get("tag_render_visible_ms")) + ", ICP " + fmt_t(st.get("register_ms"))
                                 + ", evaluate (seam fits) " + fmt_t(st.get("evaluate_ms")))
            notes.append(f"{'GO' if n.get('go') else 'NO-GO'}, {n.get('iterations')} it., {n.get('found')} of "
                         f"{n.get('points')} points found on the scan, worst fit {n.get('worst_fit_mm')} mm and weld point "
                         f"{n.get('worst_weld_mm')} mm off the real toe line")
        elif key.startswith("seam_fit"):
            notes.append(f"{n.get('found')} of {n.get('points')} found, worst {n.get('worst_mm')} mm off the toe line")
        elif key.startswith("plan_"):
            go = "GO" if n.get("go") else "NO-GO"
            st = n.get("steps") or {}
            if st:
                notes.append("steps: CAD " + fmt_t(st.get("read_parse_index_cad_ms")) + ", scan "
                             + fmt_t(st.get("read_parse_prepare_scan_ms")) + ", tag+render+visible "
                             + fmt_t(st.get("tag_render_visible_ms")) + ", ICP " + fmt_t(st.get("register_ms"))
                             + ", evaluate " + fmt_t(st.get("evaluate_ms")))
            notes.append(f"{go}, {n.get('iterations')} it., weld err {n.get('worst_weld_err_mm', 0):.4f} mm, pose {err(n)}, peak {n.get('peak_over_loaded')}x loaded ({n.get('peak_over_files')}x the files' bytes)")
        if key.startswith("translate"):
            notes.append(f"worst weld err {n.get('worst_weld_err_mm')} mm")
        if key.startswith("scanner_reconstruct"):
            notes.append(f"{n.get('vertices', 0):,} vertices, {n.get('triangles', 0):,} triangles")
        if key == "pick_fine" and w.get("batch"):
            notes.append(f"wasm: mean of batches of {w['batch']} picks (the browser's clock is too coarse for one)")
        if key.startswith("plan_") and not key.startswith("plan_seams_") and (w.get("steps") or {}):
            st = w["steps"]
            notes.append("wasm steps: CAD " + fmt_t(st.get("read_parse_index_cad_ms")) + ", scan "
                         + fmt_t(st.get("read_parse_prepare_scan_ms")) + ", tag+render+visible "
                         + fmt_t(st.get("tag_render_visible_ms")) + ", ICP " + fmt_t(st.get("register_ms"))
                         + ", evaluate " + fmt_t(st.get("evaluate_ms")))
        if key == "pick_fine" and o1:
            notes.append("Open3D: one cast_rays call from Python")
        if key == "index_bvh_fine" and o1:
            notes.append("Open3D: RaycastingScene (Embree) add + first cast")
        wm = num(w.get("median_ms"))
        rows.append([
            stage, case, fmt_ms(n.get("median_ms")), fmt_ms(o1.get("median_ms")), fmt_ms(o2.get("median_ms")),
            fmt_x(ratio(o1.get("median_ms"), n.get("median_ms"))), fmt_x(ratio(o2.get("median_ms"), n.get("median_ms"))),
            fmt_ms(wm), fmt_x(ratio(wm, n.get("median_ms"))),
            f"{n.get('peak_mb', 0):.1f}", "; ".join(notes),
        ])
    return rows


VARIANTS = [
    ("icp_p2pl", "icp_p2pl", "point-to-plane, scan_to_cad (default)"),
    ("icp_p2pl_c2s", "icp_p2pl", "point-to-plane, cad_to_scan"),
    ("icp_p2p", "icp_p2p", "point-to-point, scan_to_cad"),
    ("icp_p2p_c2s", "icp_p2p", "point-to-point, cad_to_scan"),
]


def icp_rows(res, group):
    rows = [["case", "variant", "weldpath (1 thread)", "Open3D 1t", "Open3D 2t", "speed-up 1t", "speed-up 2t", "incl. prep 1t / 2t", "wasm ms (x native)", "error weldpath (rot, trans mm, corners mm)", "error Open3D 1t"]]
    for sfx in res.suffixes(group):
        for ours, theirs, label in VARIANTS:
            n = res.n(f"{ours}_{sfx}")
            if not n:
                continue
            o1, o2 = res.o(1, f"{theirs}_{sfx}"), res.o(2, f"{theirs}_{sfx}")
            prep_ours = num(res.n(f"scan_load_{sfx}").get("median_ms"))
            incl = []
            for t, o in ((1, o1), (2, o2)):
                prep = num(res.o(t, f"normals_{sfx}").get("median_ms")) if theirs == "icp_p2pl" else 0.0
                a = num(o.get("median_ms"))
                b = num(n.get("median_ms"))
                incl.append(ratio(a + prep if a is not None and prep is not None else None,
                                  b + prep_ours if b is not None and prep_ours is not None else None))
            w = res.w(f"{ours}_{sfx}")
            rows.append([
                f"{sfx} ({n.get('source_points', 0):,} → {n.get('target_points', 0):,})", label,
                icp_cell(n), icp_cell(o1), icp_cell(o2),
                fmt_x(ratio(o1.get("median_ms"), n.get("median_ms"))),
                fmt_x(ratio(o2.get("median_ms"), n.get("median_ms"))),
                f"{fmt_x(incl[0])} / {fmt_x(incl[1])}",
                wasm_icp_cell(w, n),
                err(n), err(o1),
            ])
    return rows


def wasm_icp_cell(w, n):
    """The wasm time of an ICP variant and its ratio to native (above 1: wasm is slower)."""
    if not w:
        return "–"
    m = num(w.get("median_ms"))
    if m is None and num(w.get("measured_ms")) is not None:
        return f"> {fmt_ms(w['measured_ms'])} (stopped at {w.get('iterations')} it.)"
    r = ratio(m, n.get("median_ms"))
    return f"{fmt_ms(m)} ({fmt_x(r)})" if r is not None else fmt_ms(m)


def tuned_rows(res, groups=("tjoint", "bunny"), threads=1):
    """weldpath (default scan_to_cad) beside Open3D's fixed 10 mm window and its tuned
    coarse-to-fine schedule, and Open3D at equal accuracy: the fastest Open3D run (the fixed
    window or a searched candidate) whose box-corner error is at most weldpath's; when none
    reaches it, the most accurate one ("best reach"). Speed-up = Open3D time / weldpath time."""
    rows = [["case", "method", "weldpath", "error weldpath", "Open3D fixed 10 mm", "error fixed", "speed-up fixed",
             "Open3D tuned", "error tuned", "speed-up tuned", "Open3D at equal accuracy", "speed-up at equal accuracy"]]
    for group in groups:
        for sfx in res.suffixes(group):
            for name, label in (("icp_p2pl", "point-to-plane"), ("icp_p2p", "point-to-point")):
                n, fixed, tuned = res.n(f"{name}_{sfx}"), res.o(threads, f"{name}_{sfx}"), res.o(threads, f"{name}_tuned_{sfx}")
                if not n or not tuned:
                    continue
                runs = [("fixed 10 mm", fixed)] + list((tuned.get("candidates") or {tuned.get("schedule"): tuned}).items())
                runs = [(k, v) for k, v in runs if num(v.get("median_ms")) is not None and num(v.get("corner_err_mm")) is not None]
                target = num(n.get("corner_err_mm"))
                reach = [(v["median_ms"], k, v) for k, v in runs if target is not None and v["corner_err_mm"] <= target]
                if reach:
                    t, k, v = min(reach, key=lambda x: x[0])
                    eq = f"{k}: {fmt_t(t)}, corner {v['corner_err_mm']:.4f}"
                    eq_x = fmt_x(ratio(t, n.get("median_ms")))
                elif runs:
                    k, v = min(runs, key=lambda x: (x[1]["corner_err_mm"], x[1]["median_ms"]))
                    eq = f"none reaches it; best reach {k}: {fmt_t(v['median_ms'])}, corner {v['corner_err_mm']:.4f}"
                    eq_x = "–"
                else:
                    eq, eq_x = "–", "–"
                rows.append([
                    sfx, label, icp_cell(n), err(n), icp_cell(fixed), err(fixed),
                    fmt_x(ratio(fixed.get("median_ms"), n.get("median_ms"))),
                    f"{tuned.get('schedule')}: {icp_cell(tuned)}", err(tuned),
                    fmt_x(ratio(tuned.get("median_ms"), n.get("median_ms"))), eq, eq_x,
                ])
    return rows


def tuned_search_rows(res, group="tjoint", threads=1):
    """The search behind TUNED: every candidate's worst box-corner error and summed time over the
    T-joint cases where all candidates ran, best first (worst corner error, then time)."""
    rows = [["method", "candidate", "cases", "worst corner mm", "summed time"]]
    for name, label in (("icp_p2pl", "point-to-plane"), ("icp_p2p", "point-to-point")):
        table = {}
        for sfx in res.suffixes(group):
            for cand, v in (res.o(threads, f"{name}_tuned_{sfx}").get("candidates") or {}).items():
                c, t = num(v.get("corner_err_mm")), num(v.get("median_ms"))
                if c is not None and t is not None:
                    e = table.setdefault(cand, [0.0, 0.0, []])
                    e[0], e[1] = max(e[0], c), e[1] + t
                    e[2].append(sfx)
        for cand, (c, t, cases) in sorted(table.items(), key=lambda kv: (kv[1][0], kv[1][1])):
            rows.append([label, cand, ", ".join(cases), f"{c:.4f}", fmt_t(t)])
    return rows


APP_STAGES = {
    "load_cad": "read the CAD (app: at page open)",
    "load_scan": "read + prepare the scan (app: whole session)",
    "scan_call_at_open": "app: the scan call at page open (in the worker)",
    "load_scan_in_register": "prepare the scan (app: lazily, in Register)",
    "tag": "core: tag",
    "visibility": "core: visibility",
    "register": "core: register (ICP)",
    "evaluate": "core: evaluate",
    "gpu_depth_readback": "GPU depth pass + readback",
    "worker_messaging": "worker messages (post, clone, queues)",
    "worker_glue": "worker, outside the core's stages",
    "deviations": "deviations (core + colouring)",
    "rendering_other": "rendering and other page work",
    "process_output": "process, job, XML and report",
    "of which: frame after colouring": "of which: the frame after the colouring",
    "of which: click to depth pass": "of which: click to the GPU pass",
    "total": "total (click to colouring shown / process wall)",
}


def fmt_signed(v):
    """fmt_ms with the sign kept (fmt_ms reads negatives as microseconds)."""
    v = num(v)
    if v is None:
        return "–"
    return ("-" if v < 0 else "") + fmt_ms(abs(v))


def step_rows(res):
    """The STEP read of as1-oc-214.stp (step.json): Node as the CLI runs it, and the app's engine
    worker in headless Chromium."""
    st = res.step or {}
    c = st.get("chromium") or {}
    cold, warm, start = c.get("cold") or {}, c.get("warm") or {}, c.get("start") or {}
    rows = [["figure", "Node (the CLI's engine) ms", "headless Chromium (the app's engine worker) ms"]]
    rows.append(["module fetch / compile / instantiate, a fresh worker", "–",
                 " / ".join(fmt_ms(cold.get(k)) for k in ("fetch_ms", "compile_ms", "instantiate_ms")) if cold else "–"])
    rows.append(["engine start, first (cold)", fmt_ms(st.get("engine_cold_start_ms")), fmt_ms(cold.get("engine_start_ms"))])
    rows.append([f"engine start, median of {st.get('runs') or c.get('runs')} (Chromium: fresh workers)",
                 fmt_ms(st.get("engine_start_ms")), fmt_ms(start.get("engine_start_ms"))])
    rows.append(["read, first (cold) (Node: read + pack)", fmt_ms(st.get("cold_read_ms")), fmt_ms(cold.get("read_ms"))])
    rows.append(["pack (web/occt.js), first", "–", fmt_ms(cold.get("pack_ms"))])
    rows.append(["a fresh worker: posted to packed (start + read + pack + messages)", "–", fmt_ms(cold.get("wall_ms"))])
    rows.append([f"read, median of {st.get('runs') or c.get('runs')} later (Chromium: same worker; Node: read + pack)",
                 fmt_ms(st.get("read_ms")), fmt_ms(warm.get("read_ms"))])
    rows.append(["later: posted to packed (median)", "–", fmt_ms(warm.get("wall_ms"))])
    rows.append(["`weldpath mesh` end to end (median)", fmt_ms(st.get("cli_mesh_ms")), "–"])
    return rows


def step_caption(res):
    st = res.step or {}
    c = st.get("chromium") or {}
    parts = [f"`crate/benches/step_bench.mjs`: {st.get('file', 'as1-oc-214.stp')} at {st.get('params', {}).get('linearDeflection')} mm, "
             f"{st.get('params', {}).get('angularDeflection')} rad"]
    if st.get("triangles") or c.get("triangles"):
        parts.append(f"{c.get('faces') or st.get('faces')} faces, {c.get('triangles') or st.get('triangles')} triangles")
    if st.get("load_average") is not None:
        parts.append(f"Node at load {st['load_average']:.1f}")
    if c:
        parts.append(f"Chromium {c.get('chromium')} at load {c.get('load_average_start', 0):.1f} / {c.get('load_average_end', 0):.1f}")
    return "_" + "; ".join(parts) + "._"


def app_rows(res):
    """The app's Register to verdict beside the CLI's plan of the same job (app.json)."""
    rows = [["stage", "CLI ms", "app ms", "app - CLI ms"]]
    for r in (res.app or {}).get("stages", []):
        c, a = num(r.get("cli_ms")), num(r.get("app_ms"))
        d = "" if r.get("compare") is False or c is None or a is None else fmt_signed(a - c)
        rows.append([APP_STAGES.get(r["stage"], r["stage"]), fmt_ms(c), fmt_ms(a), d])
    return rows


def app_difference(app):
    d = app.get("difference", {})
    parts = [("GPU depth + readback", "gpu_visibility_readback_ms"), ("worker messaging/copies", "worker_messaging_copies_ms"),
             ("core stages", "core_stages_ms"), ("deviations", "deviations_ms"), ("rendering/other", "rendering_other_ms"),
             ("CLI-only loading", "cli_loading_ms"), ("CLI process/output", "cli_process_output_ms")]
    return (f"app - CLI = {fmt_signed(d.get('total_ms'))} ms: "
            + ", ".join(f"{name} {fmt_signed(d.get(key))} ms" for name, key in parts))


def markdown(rows):
    head = "| " + " | ".join(rows[0]) + " |"
    sep = "|" + "|".join("---" for _ in rows[0]) + "|"
    body = ["| " + " | ".join(str(c).replace("|", "/") for c in r) + " |" for r in rows[1:]]
    return "\n".join([head, sep] + body)


def plain(rows):
    widths = [max(len(str(r[i])) for r in rows) for i in range(len(rows[0]))]
    lines = []
    for k, r in enumerate(rows):
        lines.append("  ".join(str(c).ljust(widths[i]) for i, c in enumerate(r)).rstrip())
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# Targets


def wasm_module_gzip():
    for p in ("target/pkg/weldpath_bg.wasm", "dist/pkg/weldpath_bg.wasm"):
        path = os.path.join(ROOT, p)
        if os.path.exists(path):
            with open(path, "rb") as f:
                raw = f.read()
            return p, len(raw), len(gzip.compress(raw, 9))
    return None


def targets(res):
    """(target, measured, verdict) rows."""
    out = [["target", "measured", "verdict"]]

    def add(name, measured, ok):
        verdict = "n/a" if ok is None else ("met" if ok else "MISSED")
        out.append([name, measured, verdict])

    for size in ("100k", "1m"):
        for ours, theirs, label in VARIANTS[:3:2]:
            n = res.n(f"{ours}_{size}")
            if not n:
                continue
            for t in (1, 2):
                o = res.o(t, f"{theirs}_{size}")
                r = ratio(o.get("median_ms"), n.get("median_ms"))
                better = all(
                    num(n.get(k)) is not None and num(o.get(k)) is not None and n[k] <= o[k]
                    for k in ("rot_err_deg", "trans_err_mm")
                )
                ok = None if r is None else (r >= 1.5 and better)
                miss = "" if r is None or r >= 1.5 else f" (needs {1.5 / r:.2f}x more)"
                add(f"ICP {label.split(',')[0]} {size}: ≥ 1.5x Open3D {t}t, error ≤ Open3D's",
                    f"{fmt_x(r)}{miss}; error {err(n)} vs {err(o)}", ok)
    k = res.n("pick_fine")
    add("pick < 1 ms on 1M triangles", fmt_t(k.get("median_ms")), None if not k else k["median_ms"] < 1.0)
    for key, label in (("index_bvh_fine", "BVH, 1M triangles"), ("index_kd_1m", "k-d tree, 1M points")):
        k = res.n(key)
        if k:
            add(f"index build < 300 ms native ({label})", fmt_t(k["median_ms"])
                + ("" if k["median_ms"] < 300 else f" ({k['median_ms'] / 300:.2f}x over)"), k["median_ms"] < 300)
    k = res.n("parse_stl_fine")
    if k:
        add("1M-triangle binary STL parsed < 200 ms native", fmt_t(k["median_ms"])
            + ("" if k["median_ms"] < 200 else f" ({k['median_ms'] / 200:.2f}x over)"), k["median_ms"] < 200)
    kw = res.w("parse_stl_fine")
    wm = num(kw.get("median_ms"))
    add("1M-triangle binary STL parsed < 400 ms wasm",
        fmt_t(wm) + ("" if wm is None or wm < 400 else f" ({wm / 400:.2f}x over)"),
        None if wm is None else wm < 400)
    k = res.n("visibility_1m")
    if k:
        add("visibility of 1M samples < 20 ms", fmt_t(k["median_ms"])
            + ("" if k["median_ms"] < 20 else f" ({k['median_ms'] / 20:.2f}x over)"), k["median_ms"] < 20)
    k = res.n("plan_fine_1m")
    kw = res.w("plan_fine_1m")
    if k:
        wm = num(kw.get("median_ms"))
        add("end to end 1M scan + 1M-triangle CAD ≤ 1 s (headless Chromium)",
            f"wasm {fmt_t(wm)}" + ("" if wm is None or wm <= 1000 else f" ({wm / 1000:.2f}x over)")
            + f"; native {fmt_t(k['median_ms'])}",
            None if num(kw.get("median_ms")) is None else kw["median_ms"] <= 1000)
        add("peak memory ≤ 3x the loaded data (plan, fine CAD + 1M scan)",
            f"{k.get('peak_mb')} MB = {k.get('peak_over_loaded')}x the {k.get('loaded_mb')} MB loaded "
            f"({k.get('peak_over_files')}x the {k.get('file_mb')} MB of the two files; each file's bytes are dropped once parsed)",
            k.get("peak_over_loaded", 99) <= 3.0)
    k, kw = res.n("place_1m"), res.w("place_1m")
    if k or kw:
        nm, wm = num(k.get("median_ms")), num(kw.get("median_ms"))
        right = all(c.get("placed_right", False) for c in (k, kw) if c)
        cpu = num(k.get("cpu_median_ms"))
        add("automatic placement of a 100k-point scan on the 1M-triangle CAD ≤ 2 s native, ≤ 4 s in headless Chromium (placed right)",
            f"native {fmt_t(nm)}" + (f" (thread CPU {fmt_t(cpu)})" if cpu is not None else "")
            + f"; wasm {fmt_t(wm)}; weld points {k.get('weld_err_mm', kw.get('weld_err_mm'))} mm from the truth"
            + ("" if right else "; NOT placed right"),
            None if nm is None or wm is None else (nm <= 2000 and wm <= 4000 and right))
    for key, label in (("robot_ik_10k_abb_irb2600", "OPW, ABB IRB 2600"), ("robot_ik_10k_ur10e", "UR10e")):
        k = res.n(key)
        if k:
            add(f"IK of 10,000 targets with configuration selection ≤ 10 ms native ({label})",
                fmt_t(k["median_ms"]) + ("" if k["median_ms"] <= 10 else f" ({k['median_ms'] / 10:.2f}x over)"),
                k["median_ms"] <= 10)
        wm = num(res.w(key).get("median_ms"))
        if wm is not None:
            add(f"IK of 10,000 targets with configuration selection ≤ 20 ms in wasm ({label})",
                fmt_t(wm) + ("" if wm <= 20 else f" ({wm / 20:.2f}x over)")
                + (f"; {fmt_x(ratio(wm, k.get('median_ms')))} native" if k else ""), wm <= 20)
    k, kw = res.n("parse_pcd_1m"), res.w("parse_pcd_1m")
    if k:
        r = ratio(kw.get("median_ms"), k["median_ms"])
        add("1M-point binary PCD ≤ 100 ms native and within 2x in wasm",
            f"native {fmt_t(k['median_ms'])}; wasm {fmt_t(kw.get('median_ms'))} ({fmt_x(r)})",
            None if r is None else (k["median_ms"] <= 100 and r <= 2.0))
    k, kw = res.n("seam_follow_fine"), res.w("seam_follow_fine")
    if k:
        add("seam: edge following and sampling of 2,000 points on the 1M-triangle CAD ≤ 50 ms native",
            f"native {fmt_t(k['median_ms'])} ({k.get('points')} points); wasm {fmt_t(kw.get('median_ms'))}",
            k["median_ms"] <= 50)
    k, kw = res.n("seam_fit_1m"), res.w("seam_fit_1m")
    if k or kw:
        nm, wm = num(k.get("median_ms")), num(kw.get("median_ms"))
        add("seam fits of 2,000 points on the 1M scan ≤ 200 ms native, ≤ 400 ms wasm",
            f"native {fmt_t(nm)}; wasm {fmt_t(wm)}",
            None if nm is None or wm is None else (nm <= 200 and wm <= 400))
    k, kw = res.n("plan_seams_fine_1m"), res.w("plan_seams_fine_1m")
    if k or kw:
        wm = num(kw.get("median_ms"))
        add("the whole plan of a 2,000-seam-point job on the 1M scan ≤ 1.5 s (headless Chromium)",
            f"wasm {fmt_t(wm)}" + ("" if wm is None or wm <= 1500 else f" ({wm / 1500:.2f}x over)")
            + f"; native {fmt_t(k.get('median_ms'))}", None if wm is None else wm <= 1500)
    c = (res.step or {}).get("chromium") or {}
    if c.get("cold"):
        cold = c["cold"]
        wall = num(cold.get("wall_ms"))
        add("as1-oc-214.stp to a mesh in headless Chromium ≤ 3 s at the default deflection (module start included)",
            f"{fmt_t(wall)} in a fresh engine worker (module start {fmt_t(cold.get('engine_start_ms'))}, read "
            f"{fmt_t(cold.get('read_ms'))}, pack {fmt_t(cold.get('pack_ms'))}); a second read {fmt_t(c.get('warm', {}).get('wall_ms'))}"
            + ("" if wall is None or wall <= 3000 else f" ({wall / 3000:.2f}x over)"), None if wall is None else wall <= 3000)
    k, kw = res.n("scanner_reconstruct_1280x1024"), res.w("scanner_reconstruct_1280x1024")
    kp = res.w("scanner_png_1280x1024")
    if k or kw:
        add("one 1280x1024 stripe image to a meshed patch ≤ 40 ms (wasm)",
            f"wasm {fmt_t(kw.get('median_ms'))} (from PNG bytes {fmt_t(kp.get('median_ms'))}); "
            f"native {fmt_t(k.get('median_ms'))} (from PNG bytes {fmt_t(res.n('scanner_png_1280x1024').get('median_ms'))})",
            None if num(kw.get("median_ms")) is None else kw["median_ms"] <= 40)
    k = res.n("programs_2000")
    if k:
        add("every robot program (KRL, Fanuc, URScript, INFORM, RAPID) of a 2,000-point job ≤ 20 ms",
            fmt_t(k["median_ms"]) + ("" if k["median_ms"] <= 20 else f" ({k['median_ms'] / 20:.2f}x over)")
            + (f"; thread CPU time {fmt_t(k['cpu_median_ms'])}" if num(k.get("cpu_median_ms")) is not None else ""),
            k["median_ms"] <= 20)
    if res.wasm:
        ratios = []
        for key, w in res.wasm.get("cases", {}).items():
            r = ratio(w.get("median_ms"), res.n(key).get("median_ms"))
            if r is not None:
                ratios.append((r, key))
        if ratios:
            ratios.sort(reverse=True)
            within = sum(1 for r, _ in ratios if r <= 2.0)
            worst = ", ".join(f"{key} {r:.2f}x" for r, key in ratios[:3])
            median_r = sorted(r for r, _ in ratios)[len(ratios) // 2]
            add("wasm within 2x of native",
                f"{within} of {len(ratios)} cases within 2x (median {median_r:.2f}x); worst: {worst}",
                ratios[0][0] <= 2.0)
    else:
        add("wasm within 2x of native", "no bench-output/wasm.json", None)
    m = wasm_module_gzip()
    if m:
        add("wasm module ≤ 1 MB gzip", f"{m[0]}: {m[1] / 1e6:.2f} MB, {m[2] / 1e6:.3f} MB gzip -9", m[2] <= 1_000_000)
    else:
        add("wasm module ≤ 1 MB gzip", "no wasm build found", None)
    return out


# ---------------------------------------------------------------------------------------------
# The plot: ICP time against scan size (log-log), point-to-plane and point-to-point panels


def svg_plot(res, path):
    sizes = [s for s in ("20k", "100k", "1m") if res.n(f"icp_p2pl_{s}")]
    xs = {s: res.scan_points(s) or res.n(f"scan_load_{s}").get("points") for s in sizes}
    series = [
        ("weldpath native (scan_to_cad)", "#1f77b4", "", lambda m, s: res.n(f"{m}_{s}")),
        ("weldpath native (cad_to_scan)", "#1f77b4", "6,4", lambda m, s: res.n(f"{m}_c2s_{s}")),
        ("weldpath wasm (scan_to_cad)", "#2ca02c", "", lambda m, s: res.w(f"{m}_{s}")),
        ("Open3D 0.20, 1 thread", "#d62728", "", lambda m, s: res.o(1, f"{m}_{s}")),
        ("Open3D 0.20, 2 threads", "#ff7f0e", "", lambda m, s: res.o(2, f"{m}_{s}")),
    ]
    panels = [("icp_p2pl", "ICP point-to-plane"), ("icp_p2p", "ICP point-to-point")]
    values = []
    for m, _ in panels:
        for _, _, _, get in series:
            for s in sizes:
                v = num(get(m, s).get("median_ms"))
                if v:
                    values.append(v)
    if not values or not sizes:
        return False
    lo = 10 ** math.floor(math.log10(min(values)))
    hi = 10 ** math.ceil(math.log10(max(values)))
    xlo, xhi = min(xs.values()) / 1.6, max(xs.values()) * 1.6
    W, H, pw, ph, ml, mt = 1000, 470, 380, 300, 80, 50
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="12">',
             '<rect width="100%" height="100%" fill="white"/>',
             f'<text x="{W / 2}" y="22" text-anchor="middle" font-size="15">ICP time against scan size (median of repeated runs, {datetime.date.today()})</text>']
    for k, (m, title) in enumerate(panels):
        x0 = ml + k * (pw + 110)
        fx = lambda x: x0 + pw * (math.log10(x) - math.log10(xlo)) / (math.log10(xhi) - math.log10(xlo))
        fy = lambda y: mt + ph - ph * (math.log10(y) - math.log10(lo)) / (math.log10(hi) - math.log10(lo))
        parts.append(f'<text x="{x0 + pw / 2}" y="{mt - 10}" text-anchor="middle" font-size="13">{title}</text>')
        parts.append(f'<rect x="{x0}" y="{mt}" width="{pw}" height="{ph}" fill="none" stroke="#444"/>')
        e = math.floor(math.log10(lo))
        while 10 ** e <= hi * 1.0001:
            y = fy(10 ** e)
            parts.append(f'<line x1="{x0}" y1="{y:.1f}" x2="{x0 + pw}" y2="{y:.1f}" stroke="#ddd"/>')
            label = f"{10 ** e:g} ms" if e < 3 else f"{10 ** (e - 3):g} s"
            parts.append(f'<text x="{x0 - 6}" y="{y + 4:.1f}" text-anchor="end">{label}</text>')
            e += 1
        for size in sizes:
            x = fx(xs[size])
            parts.append(f'<line x1="{x:.1f}" y1="{mt}" x2="{x:.1f}" y2="{mt + ph}" stroke="#ddd"/>')
            parts.append(f'<text x="{x:.1f}" y="{mt + ph + 16}" text-anchor="middle">{size.upper() if size.endswith("m") else size}</text>')
        parts.append(f'<text x="{x0 + pw / 2}" y="{mt + ph + 34}" text-anchor="middle">scan points (source: as many visible CAD samples)</text>')
        for name, color, dash, get in series:
            pts = [(fx(xs[s]), fy(v)) for s in sizes if (v := num(get(m, s).get("median_ms")))]
            if not pts:
                continue
            d = f' stroke-dasharray="{dash}"' if dash else ""
            parts.append(f'<polyline fill="none" stroke="{color}" stroke-width="2"{d} points="' + " ".join(f"{x:.1f},{y:.1f}" for x, y in pts) + '"/>')
            for x, y in pts:
                parts.append(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="3.5" fill="{color}"/>')
    ly = mt + ph + 55
    for k, (name, color, dash, _) in enumerate(series):
        x = ml + (k % 3) * 300
        y = ly + (k // 3) * 18
        d = f' stroke-dasharray="{dash}"' if dash else ""
        parts.append(f'<line x1="{x}" y1="{y}" x2="{x + 30}" y2="{y}" stroke="{color}" stroke-width="2"{d}/>')
        parts.append(f'<text x="{x + 36}" y="{y + 4}">{name}{"" if name.find("wasm") < 0 or res.wasm else " (no wasm run yet)"}</text>')
    parts.append("</svg>")
    with open(path, "w") as f:
        f.write("\n".join(parts) + "\n")
    return True


# ---------------------------------------------------------------------------------------------


def machine():
    cpu = ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        rustc = subprocess.run(["rustc", "--version"], capture_output=True, text=True).stdout.strip()
    except OSError:
        rustc = ""
    return {"cpu": cpu, "cores": os.cpu_count(), "os": platform.platform(), "rustc": rustc,
            "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None}


def loads(run):
    a, b = run.get("load_average_start"), run.get("load_average_end")
    if not a or not b:
        return "?"
    return f"{a[0]:.1f} / {b[0]:.1f}"


def main():
    parser = argparse.ArgumentParser(description="merge and report the bench results")
    parser.add_argument("--out", default=os.path.join(ROOT, "bench-output"))
    parser.add_argument("--markdown", default=os.path.join(ROOT, "BENCHMARKS.md"))
    parser.add_argument("--partial", nargs="+", metavar="DIR",
                        help="partial runs' output folders (each a WELDPATH_BENCH_OUT, merged in order): their "
                             "figures go to BENCHMARKS.md's section of partial runs, the last full run's stay")
    args = parser.parse_args()
    if args.partial:
        return partial(args.partial, args.markdown)
    res = Results(os.path.abspath(args.out))
    if not res.native["cases"]:
        sys.exit(f"no native results in {args.out}/native.json: run `cargo bench -p weldpath --bench pipeline` first")
    info = machine()
    merged = {
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "machine": info,
        "settings": res.manifest.get("settings"),
        "native": res.native,
        "open3d_1t": res.o1,
        "open3d_2t": res.o2,
        "wasm": res.wasm,
        "app": res.app,
    }
    with open(os.path.join(args.out, "results.json"), "w") as f:
        json.dump(merged, f, indent=1)
    plotted = svg_plot(res, os.path.join(args.out, "time_vs_size.svg"))

    stages = stage_rows(res)
    icp_t = icp_rows(res, "tjoint")
    icp_b = icp_rows(res, "bunny")
    goals = targets(res)
    print("\n== Stages (median ms; speed-up = Open3D / weldpath) ==\n" + plain(stages))
    print("\n== ICP, T-joint (source = visible CAD samples, target = scan; 10 mm, 60 iterations) ==\n" + plain(icp_t))
    if len(icp_b) > 1:
        print("\n== ICP, Stanford bunny range scans to their model ==\n" + plain(icp_b))
    tuned_t = tuned_rows(res)
    if len(tuned_t) > 1:
        print("\n== Open3D at its best settings (1 thread): fixed 10 mm window vs tuned coarse-to-fine ==\n" + plain(tuned_t))
        search_t = tuned_search_rows(res)
        if len(search_t) > 1:
            print("\n== The tuned candidates on the T-joint cases (worst corner error, then time) ==\n" + plain(search_t))
    if res.app:
        print(f"\n== The app: Register to verdict (median of {res.app.get('runs')}) vs the CLI's plan ==\n" + plain(app_rows(res)))
        print(app_difference(res.app))
    print("\n== Targets ==\n" + plain(goals))
    print(f"\nwrote {args.out}/results.json" + (f", {args.out}/time_vs_size.svg" if plotted else ""))

    quick = res.native.get("quick")
    o3d_version = res.o1.get("open3d_version") or res.o2.get("open3d_version") or "?"
    section = [
        BEGIN,
        "",
        f"_Generated by `crate/benches/report.py` on {merged['date']}"
        + (f" from the run started {datetime.datetime.fromtimestamp(res.native['started_unix']).isoformat(timespec='minutes')}"
           if res.native.get("started_unix") else "")
        + (" from a QUICK run (one repetition, no 1M cases): not a measurement" if quick else "")
        + f"; {info['cpu']}, {info['cores']} cores (shared), load average at the end "
        + (", ".join(f"{x:.1f}" for x in info["load_average"]) if info["load_average"] else "?")
        + f"; {info['rustc']}; Open3D {o3d_version}; native bench {res.native.get('total_s')} s, Open3D "
        f"{res.o1.get('total_s')} s (1 thread) and {res.o2.get('total_s')} s (2 threads); 1-minute load "
        f"average at start / end: native {loads(res.native)}, Open3D 1t {loads(res.o1)}, 2t {loads(res.o2)}"
        + (f"; wasm: Chromium {res.wasm.get('chromium')}, {res.wasm.get('total_s')} s, load {loads(res.wasm)}"
           + (", QUICK (not a measurement)" if res.wasm.get("quick") else "") if res.wasm else "; no wasm run")
        + "._",
        "",
        "Times in ms, medians; speed-up = Open3D time / weldpath time (above 1: weldpath is faster). "
        "weldpath is single-threaded in every row. \"incl. prep\" adds each side's scan preparation "
        "(weldpath: `Scan::from_mesh`, i.e. voxel grid, k-d tree and normals; Open3D: `estimate_normals` "
        "KNN 16 for point-to-plane, nothing for point-to-point). Errors: rotation (deg), translation (mm) "
        "and largest bounding-box corner distance (mm) of the result against the truth.",
        "",
        "### Targets",
        "",
        markdown(goals),
        "",
        "### ICP on the T-joint cases",
        "",
        markdown(icp_t),
        "",
    ]
    if len(icp_b) > 1:
        section += ["### ICP on the Stanford bunny range scans", "", markdown(icp_b), ""]
    if len(tuned_t) > 1:
        section += ["### Open3D at its best settings (1 thread)", "",
                    "weldpath's default `scan_to_cad` against Open3D's fixed 10 mm window and its tuned coarse-to-fine "
                    "schedule (`open3d_bench.py`: `TUNED`; \"pyramid\": the stages of 2 mm and more on clouds "
                    "voxel-downsampled to window / 4). Equal accuracy: the fastest Open3D run (the fixed window or a "
                    "searched candidate) whose box-corner error is at most weldpath's, else the most accurate one "
                    "(\"best reach\", no ratio). Neither side's scan preparation is included.",
                    "", markdown(tuned_t), ""]
        if len(tuned_search_rows(res)) > 1:
            section += ["The search (every candidate once on the T-joint cases; `TUNED` is the best by worst corner "
                        "error, then by time, among those within 10 % of the best):", "",
                        markdown(tuned_search_rows(res)), ""]
    section += ["### The other stages", "", markdown(stages), ""]
    if res.step:
        section += ["### STEP: as1-oc-214.stp through the CAD engine", "", step_caption(res), "", markdown(step_rows(res)), ""]
    if res.app:
        a = res.app
        section += ["### The app: Register to verdict", "",
                    f"_`crate/benches/app_bench.mjs`, {a.get('date')}: Chromium {a.get('chromium')}, {a.get('renderer')}, "
                    f"{a.get('viewport')}, median of {a.get('runs')} runs after {a.get('warmup')} warm-up, load {loads(a)}; "
                    f"the CLI's plan of the same job in the same run._", "",
                    markdown(app_rows(res)), "", app_difference(a) + ".", ""]
    if plotted:
        section += ["![ICP time against scan size](bench-output/time_vs_size.svg)", "",
                    "(`bench-output/time_vs_size.svg`, written by the run; not committed.)", ""]
    section.append(END)
    text = "\n".join(section)
    try:
        with open(args.markdown) as f:
            doc = f.read()
    except OSError:
        doc = "# Benchmarks\n\n"
    if BEGIN in doc and END in doc:
        doc = doc[: doc.index(BEGIN)] + text + doc[doc.index(END) + len(END):]
    else:
        doc = doc.rstrip() + "\n\n## Figures of the last run\n\n" + text + "\n"
    with open(args.markdown, "w") as f:
        f.write(doc)
    print(f"refreshed the figures in {args.markdown}")
    # Issue 17: the placement success rates (crate/benches/placement_report.py), their own section.
    sys.path.insert(0, HERE)
    import placement_report
    placement_report.refresh(args.markdown, os.path.join(args.out, "placement"))


def run_line(name, run):
    """One line of a partial run's header: what ran, when, how long, the load."""
    if not run:
        return None
    when = datetime.datetime.fromtimestamp(run["started_unix"]).isoformat(timespec="minutes") if run.get("started_unix") else "?"
    only = run.get("only")
    extra = f", WELDPATH_BENCH_ONLY={','.join(only) if isinstance(only, list) else only}" if only else ""
    return f"{name} started {when}, {run.get('total_s')} s{extra}, 1-minute load average at start / end {loads(run)}"


def partial(dirs, markdown_path):
    """The section of partial runs: the figures of `dirs` (merged in order) between the partial
    markers of BENCHMARKS.md; the last full run's section is left as it is."""
    runs = [Results(os.path.abspath(d)) for d in dirs]
    info = machine()
    lines = []
    for d, r in zip(dirs, runs):
        parts = [run_line("native", r.native if r.native.get("cases") else None), run_line("wasm (Chromium "
                 + str((r.wasm or {}).get("chromium")) + ")", r.wasm)]
        if r.step:
            parts.append("STEP " + step_caption(r).strip("_").rstrip("."))
        parts = [p for p in parts if p]
        if parts:
            lines.append(f"- `{d}`: " + "; ".join(parts) + ".")
    res = Results(os.path.abspath(dirs[0]))
    for other in runs[1:]:
        res.absorb(other)
    stages = stage_rows(res)
    goals = targets(res)
    print("\n== Stages (partial runs) ==\n" + plain(stages))
    print("\n== Targets (partial runs) ==\n" + plain(goals))
    section = [
        PARTIAL_BEGIN, "",
        f"_Generated by `crate/benches/report.py --partial` on {datetime.datetime.now().isoformat(timespec='seconds')} "
        f"from partial runs (not a whole `make bench`); {info['cpu']}, {info['cores']} cores (shared), load average at the end "
        + (", ".join(f"{x:.1f}" for x in info["load_average"]) if info["load_average"] else "?") + f"; {info['rustc']}._",
        "", *lines, "",
        "### Targets (the rows these runs measured)", "", markdown(goals), "",
        "### Stages", "", markdown(stages), "",
    ]
    if res.step:
        section += ["### STEP: as1-oc-214.stp through the CAD engine", "", step_caption(res), "", markdown(step_rows(res)), ""]
    section.append(PARTIAL_END)
    text = "\n".join(section)
    try:
        with open(markdown_path) as f:
            doc = f.read()
    except OSError:
        doc = "# Benchmarks\n\n"
    if PARTIAL_BEGIN in doc and PARTIAL_END in doc:
        doc = doc[: doc.index(PARTIAL_BEGIN)] + text + doc[doc.index(PARTIAL_END) + len(PARTIAL_END):]
    elif "## Figures of the last run" in doc:
        at = doc.index("## Figures of the last run")
        doc = doc[:at] + "## Figures of partial runs\n\n" + text + "\n\n" + doc[at:]
    else:
        doc = doc.rstrip() + "\n\n## Figures of partial runs\n\n" + text + "\n"
    with open(markdown_path, "w") as f:
        f.write(doc)
    print(f"refreshed the partial runs' figures in {markdown_path}")


if __name__ == "__main__":
    main()
