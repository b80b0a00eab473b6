"""Rewrite the benchmark tables of docs/benchmarks.md and README.md's summary from
bench/results/*.json (run by make bench), so every figure there has a results file and a
command behind it.

    python bench/readme_tables.py [--check]      (--check: fail if a page is out of date)

A table sits between <!-- bench:NAME --> and <!-- /bench:NAME --> in its page.
"""
import json
import os
import re
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
README = os.path.join(HERE, "..", "README.md")
BENCHMARKS = os.path.join(HERE, "..", "docs", "benchmarks.md")
ENVS = {"py311": "bpy 4.5 / Python 3.11", "py313": "bpy 5.3 / Python 3.13"}


def load(name, env):
    path = os.path.join(HERE, "results", f"{name}-{env}.json")
    if not os.path.isfile(path):
        return None
    with open(path) as fh:
        return json.load(fh)


def sec(v, digits=2):
    return "–" if v is None else f"{v:.{digits}f}"


def ratio(v):
    return "–" if v is None else (f"{v:.0f}×" if v >= 10 else f"{v:.1f}×")


def num(v):
    return f"{v:,}".replace(",", " ")


def provenance(data, name):
    env = data["environment"]
    libs = ", ".join(f"{k} {env[k]}" for k in ("numpy", "scipy", "POT", "bpy") if env.get(k))
    return f"`bench/results/{name}` ({env['date']}, {env['cpus']} CPUs, Python {env['python']}, {libs})"


def transport_table():
    data = load("transport", "py311")
    if data is None:
        return "(no results yet: run `make bench`)"
    other = load("transport", "py313")
    other_rows = {(r["problem"], r["n"]): r for r in (other or {}).get("rows", [])}
    lines = ["| problem | n | ours 1 thread s | ours 2 threads s | runs | ours MB | pivots | cert | POT `emd` s "
             "| POT MB | speed-up (1 thread) | mem ratio | POT lazy s | speed-up | cost rel. diff | 3.13: 1 / 2 threads s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in data["rows"]:
        o1, o2 = r["ours_1t"], r["ours_2t"]
        dense, lazy = r.get("pot_emd"), r.get("pot_lazy")
        sp_dense = dense["seconds"] / o1["min"] if dense else None
        sp_lazy = lazy["seconds"] / o1["min"] if lazy and lazy.get("cost") is not None else None
        mem = dense["peak_mb"] / max(o1["peak_mb"], 1e-9) if dense else None
        diffs = [r.get(k) for k in ("cost_rel_diff_emd", "cost_rel_diff_lazy") if r.get(k) is not None]
        cert = min(o1["certificate_worst"], o2["certificate_worst"])
        o = other_rows.get((r["problem"], r["n"]))
        py313 = f"{sec(o['ours_1t']['min'])} / {sec(o['ours_2t']['min'])}" if o else "–"
        runs = o1["runs"] if o1["runs"] == 1 else f"{o1['runs']} (median {sec(o1['median'])})"
        lines.append(f"| {r['problem']} | {num(r['n'])} | {sec(o1['min'])} | {sec(o2['min'])} | {runs} | "
                     f"{o1['peak_mb']:.0f} | {num(o1['pivots'])} | {cert:.0e} | {sec(dense and dense['seconds'])} | "
                     f"{'–' if not dense else f'{dense['peak_mb']:.0f}'} | {ratio(sp_dense)} | {ratio(mem)} | "
                     f"{sec(lazy and lazy['seconds'])} | {ratio(sp_lazy)} | "
                     f"{'–' if not diffs else f'{max(diffs):.0e}'} | {py313} |")
    exps = data.get("exponents", {})
    exp_text = "; ".join(f"{k.replace(' / ', ': ')} n^{v:.2f}" for k, v in exps.items())
    failures = [f"{r['problem']} {r['n']}: {f}" for r in data["rows"] for k in ("ours_1t", "ours_2t") for f in r[k]["failures"]]
    return "\n".join(lines) + (f"\n\nScaling (least squares on log t against log n): {exp_text}." if exp_text else "") + \
        f"\n\nFrom {provenance(data, 'transport-py311.json')}" + \
        (f" and `transport-py313.json` ({other['environment']['date']})" if other else "") + \
        (". Certificate failures: " + "; ".join(failures) if failures else
         ". Every result of ours passed the independent certificate check.")


# Published timings of other exact solvers on DOTmark (their papers, their machines), quoted
# beside ours; not measured here.
DOTMARK_ANCHORS = ("Published for comparison (their machines, not measured here): Schmitzer's sparse multiscale "
                   "solver with LEMON inside, 128 x 128 pairs in 1.0-3.1 s, and GridOT 0.42-0.77 s (Schrieber et al. "
                   "2017, DOTmark); the paper's own network simplex needed 4 min 14 s for 16k bins (its Table 1).")


def dotmark_table():
    # Python 3.13 first (the sizes only run there, 96² with POT and 512², are in it), 3.11 beside.
    data = load("dotmark", "py313") or load("dotmark", "py311")
    if data is None:
        return "(no results yet: run `make bench`)"
    other = {(r["class"], r["size"], r.get("seed", 0)): r for r in (load("dotmark", "py311") or {}).get("rows", [])}
    lines = ["| class | n × n | zero bins | ours 1 thread s | ours 2 threads s | pivots | rounds | cert | POT `emd` s "
             "| speed-up (1 thread) | cost rel. diff | 3.11: 1 / 2 threads s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in data["rows"]:
        if r.get("seed", 0):
            continue  # more pairs of a class: the line under the table
        o1, o2, pot = r["ours_1t"], r["ours_2t"], r.get("pot_emd")
        o = other.get((r["class"], r["size"], 0))
        py313 = f"{sec(o['ours_1t']['min'])} / {sec(o['ours_2t']['min'])}" if o else "–"
        lines.append(f"| {r['class']} | {r['size']}² | {num(r['zero_bins'])} | {sec(o1['min'])} | {sec(o2['min'])} | "
                     f"{num(o1['pivots'])} | {o1['rounds']} | {min(o1['certificate_worst'], o2['certificate_worst']):.0e} | "
                     f"{sec(pot and pot['seconds'])} | {ratio(pot and pot['seconds'] / o1['min'])} | "
                     f"{'–' if not pot else f'{r['cost_rel_diff']:.0e}'} | {py313} |")
    failures = [f"{r['class']} {r['size']}²: {f}" for r in data["rows"] for k in ("ours_1t", "ours_2t")
                for f in r.get(k, {}).get("failures", [])]
    extra = [r for r in data["rows"] if r.get("seed", 0)]
    extra_text = ""
    if extra:
        size = extra[0]["size"]
        seeds = sorted({r["seed"] for r in extra})
        per_class = []
        for kind in dict.fromkeys(r["class"] for r in extra):
            mine = [r for r in extra if r["class"] == kind]
            times = " / ".join(sec(r["ours_1t"]["min"]) for r in mine)
            o = [other.get((kind, size, r["seed"])) for r in mine]
            alt = " / ".join(sec(x["ours_1t"]["min"]) for x in o if x)
            per_class.append(f"{kind} {times}" + (f" ({alt})" if alt else ""))
        worst = max(extra, key=lambda r: r["ours_1t"]["min"])
        alt_rows = [x for x in (other.get((r["class"], size, r["seed"])) for r in extra) if x]
        alt_worst = max(alt_rows, key=lambda r: r["ours_1t"]["min"]) if alt_rows else None
        extra_text = (f"\n\nMore pairs per class at {size}² (seeds {', '.join(map(str, seeds))}; ours, 1 thread, s; "
                      f"3.11 in brackets): " + "; ".join(per_class) +
                      f". Slowest: {worst['class']} seed {worst['seed']}, {sec(worst['ours_1t']['min'])} s" +
                      (f" (3.11: {alt_worst['class']} seed {alt_worst['seed']}, {sec(alt_worst['ours_1t']['min'])} s)"
                       if alt_worst else "") + ".")
    runs = max(r["ours_1t"]["runs"] for r in data["rows"] if r["size"] <= 128)
    runs_256 = max((r["ours_1t"]["runs"] for r in data["rows"] if r["size"] == 256), default=1)
    at_256 = f", of {runs_256} at 256²" if runs_256 > 1 else ""
    after = "512²" if runs_256 > 1 else "256²"
    return "\n".join(lines) + f"\n\nFrom {provenance(data, 'dotmark-py313.json')}; ours the min of {runs} runs up to 128²{at_256}, taken round-robin over the pairs of a size (a slow spell of the machine then costs every pair one run), one run from {after}; POT one run" + \
        (". Certificate failures: " + "; ".join(failures) if failures else ", every certificate checked.") + \
        extra_text + "\n\n" + DOTMARK_ANCHORS


def interpolate_table():
    runs = {env: load("interpolate", env) for env in ENVS}
    base = runs["py311"] or runs["py313"]
    if base is None:
        return "(no results yet: run `make bench`)"
    lines = ["| example | fit s | residual | pipeline s (3.11 / 3.13) | of which 5 frames s | particles |",
             "|---|---|---|---|---|---|"]
    other = {r["example"]: r for r in (runs["py313"] or {}).get("rows", [])}
    for r in base["rows"]:
        o = other.get(r["example"])
        lines.append(f"| {r['example']} | {sec(r['fit_seconds'])} | {100 * r['fit_residual']:.3f} % | "
                     f"{sec(r['pipeline_seconds'])} / {sec(o and o['pipeline_seconds'])} | "
                     f"{sec(r['evaluate_seconds'])} | {num(r['particles'])} |")
    return "\n".join(lines) + f"\n\nOne run each, from {provenance(base, 'interpolate-py311.json')}."


def render_table():
    runs = {env: load("render_lamps", env) for env in ENVS}
    if not any(runs.values()):
        return "(no results yet: run `make bench`)"
    keyed = {env: {(r["lighting"], r["light_tree"]): r["seconds"] for r in d["rows"]} for env, d in runs.items() if d}
    labels = list(dict.fromkeys(r["lighting"] for d in runs.values() if d for r in d["rows"]))
    head = " | ".join(f"{ENVS[e]}: tree on / off" for e in keyed)
    lines = [f"| lighting | {head} |", "|---|" + "---|" * len(keyed)]
    for label in labels:
        cells = " | ".join(f"{sec(k.get((label, True)))} / {sec(k.get((label, False)))}" for k in keyed.values())
        lines.append(f"| {label} | {cells} |")
    d = next(v for v in runs.values() if v)
    return "\n".join(lines) + f"\n\nSeconds per frame, {d['size']}, {d['samples']} spp, one run each, from " + \
        provenance(d, "render_lamps-<env>.json") + "."


def stipple_table():
    runs = {env: load("stipples_envmaps", env) for env in ENVS}
    if not any(runs.values()):
        return "(no results yet: run `make bench`)"
    steps = list(dict.fromkeys(r["step"] for d in runs.values() if d for r in d["rows"]))
    by = {env: {r["step"]: r for r in d["rows"]} for env, d in runs.items() if d}
    lines = ["| step | " + " | ".join(ENVS[e] for e in by) + " |", "|---|" + "---|" * len(by)]

    def cell(r):
        if r is None:
            return "–"
        ms = r["median"] < 0.1
        v = (lambda t: f"{1000 * t:.2f} ms") if ms else (lambda t: f"{t:.2f} s")
        extra = ""
        if "irradiance_error" in r:
            extra = f"; irradiance error {100 * r['irradiance_error']:.3f} %"
        if "min_separation_px" in r:
            extra = f"; min. separation {r['min_separation_px']:.2f} px, {r['collisions']} collisions"
        if "step_ratio" in r:
            extra = (f"; a Lloyd step {1000 * r['step_seconds']:.0f} ms, k-d tree baseline "
                     f"{1000 * r['baseline_step_seconds']:.0f} ms ({r['step_ratio']:.1f}x)")
        return f"{v(r['median'])} (min {v(r['min'])}, {r['runs']} runs){extra}"

    for step in steps:
        lines.append(f"| {step} | " + " | ".join(cell(b.get(step)) for b in by.values()) + " |")
    d = next(v for v in runs.values() if v)
    return "\n".join(lines) + "\n\nMedian over the runs, from " + provenance(d, "stipples_envmaps-<env>.json") + "."


def stipple_anchor_table():
    runs = {env: load("stipple_anchors", env) for env in ENVS}
    if not any(runs.values()):
        return "(no results yet: run `make bench`)"
    lines = ["| environment | method | stipples | iterations | seconds | tone slope | tone r | cell mass spread "
             "| nn spacing min / 1st pct |", "|---|---|---|---|---|---|---|---|---|"]
    for env, d in runs.items():
        for r in (d or {}).get("rows", []):
            lines.append(f"| {ENVS[env]} | {r['method']} | {num(r['count'])} | {r['iterations']} | {r['seconds']:.2f} "
                         f"| {r['tone_slope']:.2f} | {r['tone_correlation']:.3f} | {r['cell_mass_spread']:.3f} "
                         f"| {r['nn_spacing_min']:.2f} / {r['nn_spacing_p1']:.2f} |")
    d = next(v for v in runs.values() if v)
    return "\n".join(lines) + f"\n\nSeconds: min of {d['rows'][0]['runs']} runs taken in turn, from " + \
        provenance(d, "stipple_anchors-<env>.json") + "."


def anchor_summary(rows):
    """README's line on the anchors: which we beat, and on what."""
    by = {("ours" if "ours" in r["method"] else "converged" if "converged" in r["method"] else "early"): r for r in rows}
    ours, early, done = by["ours"], by["early"], by["converged"]
    lbg = {"converged": done, "after 18 iterations": early}
    slower = [name for name, r in lbg.items() if r["seconds"] >= ours["seconds"]]
    verdict = f"ours is faster than LBG {' and '.join(slower)}" if slower else "LBG is faster either way"
    closer = any(abs(r["tone_slope"] - 1) < abs(ours["tone_slope"] - 1) for r in lbg.values())
    verdict += "; LBG follows tone more closely" if closer else "; ours follows tone as closely or more"
    return (f"| stippling against weighted LBG (Deussen et al. 2017), the same image and Lloyd step | ours "
            f"{ours['seconds']:.2f} s, tone slope {ours['tone_slope']:.2f}; LBG converged {done['seconds']:.2f} s "
            f"({done['iterations']} iterations), slope {done['tone_slope']:.2f}; LBG after 18 iterations "
            f"{early['seconds']:.2f} s, slope {early['tone_slope']:.2f}: {verdict} | stippling anchors |")


def quality_table():
    runs = {env: load("quality", env) for env in ENVS}
    if not any(runs.values()):
        return "(no results yet: run `make bench`)"
    by = {env: {r["figure"]: r for r in d["rows"]} for env, d in runs.items() if d}
    figures = list(dict.fromkeys(r["figure"] for d in runs.values() if d for r in d["rows"]))
    lines = ["| measured | " + " | ".join(ENVS[e] for e in by) + " | bound the tests hold |", "|---|" + "---|" * (len(by) + 1)]
    for name in figures:
        cells = []
        bound = None
        for b in by.values():
            r = b.get(name)
            cells.append("–" if r is None else f"{r['value']:.3g} {r['unit']}".strip())
            bound = bound or (r and r["test_bound"])
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {'–' if bound is None else f'{bound:g}'} |")
    d = next(v for v in runs.values() if v)
    return "\n".join(lines) + "\n\nOne run each, from " + provenance(d, "quality-<env>.json") + "."


def moving_sky_table():
    runs = {env: load("moving_sky", env) for env in ENVS}
    if not any(runs.values()):
        return "(no results yet: run `make bench`)"
    lines = ["| measured | " + " | ".join(ENVS[e] for e, d in runs.items() if d) + " | target |",
             "|---|" + "---|" * (sum(1 for d in runs.values() if d) + 1)]
    got = [d for d in runs.values() if d]
    rows = [("fit and transport, one pair of maps", lambda d: f"{d['bundled']['fit_seconds']:.1f} s", "≤ 10 s"),
            ("a motion layer (evaluate + write)", lambda d: f"{1000 * (d['bundled']['layer_seconds'] + d['bundled']['write_seconds']):.0f} ms "
             f"({d['bundled']['layer_size'][1]} × {d['bundled']['layer_size'][0]})", "≤ 200 ms"),
            ("motion spacing", lambda d: f"{d['bundled']['spacing_deg']:.2f}°", "≤ 1.5°"),
            ("held back at t = ½ (the bound keeping the sum ≥ 0)", lambda d: f"{100 * max(d['bundled']['held_back_half']):.3f} %", "≤ 0.1 %"),
            ("a plain clamp would remove at t = ½", lambda d: f"{100 * max(d['bundled']['raw_clamp_half']):.3f} %", "–"),
            ("energy off the linear blend, any frame", lambda d: f"{d['bundled']['energy_error']:.0e}", "≤ 1e-6"),
            ("4k skyline detail kept (correlation, t = ¼ ½ ¾)", lambda d: " / ".join(f"{c:.3f}" for c in d["skyline"]["correlation"]), "≥ 0.9"),
            ("the same at 1024 × 512 (the old frames)", lambda d: " / ".join(f"{c:.3f}" for c in d["skyline"]["at_1024x512"]), "–")]
    for label, cell, target in rows:
        lines.append(f"| {label} | " + " | ".join(cell(d) for d in got) + f" | {target} |")
    return "\n".join(lines) + "\n\nBundled sunrise.exr → sunset.exr (residual skies) and 4k maps made from them with one " \
        f"skyline painted on both; one run each, from {provenance(got[0], 'moving_sky-<env>.json')}."


def production_table():
    runs = {env: load("production_maps", env) for env in ENVS}
    if not any(runs.values()):
        return "(no results yet: run `make bench`)"
    by = {env: {(r["width"], r["operator"]): r for r in d["rows"]} for env, d in runs.items() if d}
    keys = list(dict.fromkeys((r["width"], r["operator"]) for d in runs.values() if d for r in d["rows"]))
    label = {"lights": "Environment Map to Lights (one map)", "animate": "Animate Between (two maps, Moving Sun)",
             "moving_sky": "Animate Between (two maps, Moving Sky, 150 frames)"}
    lines = ["| map | operator | " + " | ".join(f"{ENVS[e]}: s / peak GB" for e in by) + " |",
             "|---|---|" + "---|" * len(by)]
    for width, op in keys:
        cells = []
        for b in by.values():
            r = b.get((width, op))
            cells.append("–" if r is None else f"{r['seconds']:.1f} / {r['peak_mb'] / 1024:.2f}")
        lines.append(f"| {width // 1024}k × {width // 2048}k | {label[op]} | " + " | ".join(cells) + " |")
    d = next(v for v in runs.values() if v)
    return "\n".join(lines) + ("\n\nOne run each, every operator in a fresh process of an environment with only bpy "
                               "and the installed Linux zip; peak = the process's peak resident memory, Blender's "
                               "own included. From " + provenance(d, "production_maps-<env>.json") + ".")


def robustness_table():
    runs = {env: load("robustness", env) for env in ENVS}
    if not any(runs.values()):
        return "(no results yet: run `make bench`)"
    by = {env: {r["case"]: r for r in d["rows"]} for env, d in runs.items() if d}
    cases = list(dict.fromkeys(r["case"] for d in runs.values() if d for r in d["rows"]))
    lines = ["| problem | " + " | ".join(f"{ENVS[e]}: s" for e in by) + " | certified | target s |",
             "|---|" + "---|" * (len(by) + 2)]
    for case in cases:
        rows = [b.get(case) for b in by.values()]
        ok = all(r is None or r["certified"] for r in rows)
        target = next((r["target_s"] for r in rows if r and r.get("target_s")), None)
        lines.append(f"| {case} | " + " | ".join("–" if r is None else sec(r["seconds"]) for r in rows) +
                     f" | {'yes' if ok else 'NO'} | {'–' if target is None else f'≤ {target:g}'} |")
    limits = [(env, d["time_limit"]) for env, d in runs.items() if d and d.get("time_limit")]
    text = "; ".join(f"{ENVS[e]}: {t['outcome']} after {t['seconds']:.2f} s" for e, t in limits)
    case = limits[0][1]["case"] if limits else ""
    mem = {env: d.get("memory", []) for env, d in runs.items() if d}
    mem_lines = []
    for env, rows in mem.items():
        if rows:
            mem_lines.append(f"{ENVS[env]}: " + ", ".join(f"{num(r['n'])} points {r['peak_mb']:.0f} MB measured / "
                                                         f"{r['estimate_mb']:.0f} MB estimated" for r in rows))
    probes = []
    for env, run in runs.items():
        lat = (run or {}).get("memory_latency_ns") or {}
        if all(lat.get(k) and "8192 KiB" in lat[k] for k in ("before", "after")):
            probes.append(f"{ENVS[env]}: {lat['before']['8192 KiB']:.0f} ns before, {lat['after']['8192 KiB']:.0f} ns after")
    d = next(v for v in runs.values() if v)
    return "\n".join(lines) + (f"\n\n{case}: {text}." if limits else "") + \
        ("\n\nA dependent load from a random place in 8 MiB (bench/latency_probe.c; ~20 ns in a fast hour): "
         + "; ".join(probes) + "." if probes else "") + \
        ("\n\nPeak memory of a solve (random masses, n × n, a fresh process each) against the estimate "
         "`solve` checks before it starts: " + "; ".join(mem_lines) + "." if mem_lines else "") + \
        f"\n\nFrom {provenance(d, 'robustness-<env>.json')}."


def colour_table():
    runs = {env: load("colour", env) for env in ENVS}
    if not any(runs.values()):
        return "(no results yet: run `make bench`)"
    d = runs.get("py313") or runs.get("py311")
    lines = ["| method | s | peak MB | sliced W2 to the reference | RMS colour change | distinct colours | false edges | "
             + " | ".join(f"{ENVS[e]}: s" for e, v in runs.items() if v) + " |",
             "|---|---|---|---|---|---|---|" + "---|" * sum(1 for v in runs.values() if v)]
    by = {env: {r["method"]: r for r in v["rows"]} for env, v in runs.items() if v}
    for r in d["rows"]:
        other = " | ".join(sec(b.get(r["method"], {}).get("seconds")) for b in by.values())
        lines.append(f"| {r['method']} | {sec(r['seconds'])} | {r['peak_mb']} | {r['sliced_w2_to_reference']:.2f} | "
                     f"{r['rms_colour_change']:.1f} | {num(r['distinct_colours'])} | "
                     f"{100 * r['false_edge_fraction']:.1f} % | {other} |")
    return "\n".join(lines) + (f"\n\n{d['image']}, {d['inputs']}; 8-bit units; false edges: neighbouring pixels "
                               "more than 3/255 apart in the output where the source's differ by less than 1/255. "
                               "The cluster-colour rows reuse the transfer of the row above (its time). From "
                               + provenance(d, "colour-<env>.json") + ".")


def applications_table():
    runs = {env: load("applications", env) for env in ENVS}
    got = {e: d for e, d in runs.items() if d}
    if not got:
        return "(no results yet: run `make bench`)"
    head = " | ".join(ENVS[e] for e in got)
    lines = [f"| measured | t | {head} | target |", "|---|---|" + "---|" * (len(got) + 1)]
    first = next(iter(got.values()))
    for k, r in enumerate(first["brdf"]["rows"]):
        cells = " | ".join(f"{d['brdf']['rows'][k]['w2_ours']:.4f} / {d['brdf']['rows'][k]['w2_linear']:.4f} "
                           f"({d['brdf']['rows'][k]['ratio']:.2f}×)" for d in got.values())
        lines.append(f"| BRDF: W2 to the reference, ours / linear (ratio) | {r['t']:g} | {cells} | ours below |")
    for k, r in enumerate(first["brdf"]["rows"]):
        cells = " | ".join(f"{d['brdf']['rows'][k]['log_to_a']:.3f} / {d['brdf']['rows'][k]['log_to_b']:.3f}"
                           for d in got.values())
        lines.append(f"| BRDF: W2 to a / to b, over W2(a, b) | {r['t']:g} | {cells} | t / 1 − t within 0.02 |")
    for k, r in enumerate(first["brdf"]["rows"]):
        cells = " | ".join(f"{d['brdf']['rows'][k]['energy']:.3f}" for d in got.values())
        lines.append(f"| BRDF: energy of ours / linear blend's | {r['t']:g} | {cells} | ≤ 1 |")
    for k, r in enumerate(first["value_functions"]["rows"]):
        cells = " | ".join(f"{d['value_functions']['rows'][k]['ours']:.1f} % / "
                           f"{d['value_functions']['rows'][k]['linear_reward']:.1f} %" for d in got.values())
        lines.append(f"| value functions: score, ours / linear reward | {r['t']:g} | {cells} | ours above |")
    return "\n".join(lines) + f"\n\nFrom {provenance(first, 'applications-<env>.json')}."


def native_ab_rows(name="native_ab"):
    data = load(name, "py313") or load(name, "py311")
    return data, (data or {}).get("rows", [])


def native_ab_table(name="native_ab"):
    data, rows = native_ab_rows(name)
    if not rows:
        return f"No results file yet (`python bench/native_ab.py --base REV --name {name}` writes it)."
    lines = ["| problem | threads | base s | this build s | ratio | pivots base / this | cert |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        size = f"{r['size']}²" if r["size"] < 10000 else num(r["size"])
        lines.append(f"| {r['class']} {size} | {r['threads']} | {r['base']['min']:.2f} | {r['ours']['min']:.2f} | "
                     f"{r['ratio']:.2f}× | {num(r['base']['pivots'])} / {num(r['ours']['pivots'])} | "
                     f"{r['certificate_worst']:.0e} |")
    latency = (data.get("memory_latency_ns") or {}).get("before") or {}
    state = (f" A dependent load from a random place took {latency['256 KiB']:.0f} ns in 256 KiB, "
             f"{latency['2048 KiB']:.0f} ns in 2 MiB and {latency['32768 KiB']:.0f} ns in 32 MiB when the race "
             f"began (bench/latency_probe.c)." if {"256 KiB", "2048 KiB", "32768 KiB"} <= latency.keys() else "")
    return "\n".join(lines) + f"\n\nFrom {provenance(data, name + '-py313.json')}: this build " \
        f"(`{data['ours'][:12]}`) against `{data['base'][:12]}`, both compiled here by zig as the wheel is, each " \
        f"the min of {data['repeats']} runs taken round-robin over the two in one process." + state


def summary_table():
    """README's few headline figures, each from a results file (the rest: docs/benchmarks.md)."""
    lines = ["| what | measured | where |", "|---|---|---|"]
    prod = load("production_maps", "py313") or load("production_maps", "py311")
    if prod:
        by = {(r["width"], r["operator"]): r for r in prod["rows"]}
        for width in (8192, 16384):
            parts = [f"{label} {by[(width, op)]['seconds']:.1f} s / {by[(width, op)]['peak_mb'] / 1024:.1f} GB"
                     for op, label in (("lights", "map to lights"), ("animate", "two maps, Moving Sun"),
                                       ("moving_sky", "two maps, Moving Sky (150 frames)")) if (width, op) in by]
            if parts:
                lines.append(f"| {width // 1024}k × {width // 2048}k EXR, only bpy + the zip | " + "; ".join(parts) +
                             " | production maps |")
    sky = load("moving_sky", "py313") or load("moving_sky", "py311")
    if sky:
        b = sky["bundled"]
        lines.append(f"| Moving Sky, a pair of maps | fit + transport {b['fit_seconds']:.1f} s, a layer "
                     f"{1000 * (b['layer_seconds'] + b['write_seconds']):.0f} ms; motion {b['spacing_deg']:.1f}°; "
                     f"a 4k skyline's detail kept at {min(sky['skyline']['correlation']):.3f} correlation | Moving Sky |")
    dot = load("dotmark", "py313") or load("dotmark", "py311")
    if dot:
        for size in (128, 256, 512):
            rows = [r for r in dot["rows"] if r["size"] == size and "seed" not in r]
            if rows:
                t1 = [r["ours_1t"]["min"] for r in rows]
                t2 = [r["ours_2t"]["min"] for r in rows]
                peak = max(max(r["ours_1t"]["peak_mb"], r["ours_2t"]["peak_mb"]) for r in rows)
                lines.append(f"| exact transport, DOTmark-style {size}² pairs (every class) | {min(t1):.2f}–{max(t1):.2f} s "
                             f"on one thread, {min(t2):.2f}–{max(t2):.2f} s on two; certified; peak "
                             f"{peak / 1024:.2f} GB | DOTmark |" if size == 512 else
                             f"| exact transport, DOTmark-style {size}² pairs (every class) | {min(t1):.2f}–{max(t1):.2f} s "
                             f"on one thread, {min(t2):.2f}–{max(t2):.2f} s on two; certified | DOTmark |")
        for size in (64, 96):
            sp = [r["pot_emd"]["seconds"] / r["ours_1t"]["min"] for r in dot["rows"]
                  if r["size"] == size and r.get("pot_emd") and "seed" not in r]
            if sp:
                lines.append(f"| against POT's `emd` on {size}² pairs | {min(sp):.0f}–{max(sp):.0f}× faster (one thread) "
                             f"| DOTmark |")
    ab, ab_rows = native_ab_rows()
    sizes = sorted({r["size"] for r in ab_rows if r["size"] < 10000})
    if sizes:
        counts = sorted({r["threads"] for r in ab_rows})
        parts = []
        for size in sizes:
            spans = []
            for threads in counts:
                rs = [r["ratio"] for r in ab_rows if r["size"] == size and r["threads"] == threads]
                spans.append(f"{min(rs):.2f}–{max(rs):.2f}×" if rs else "–")
            parts.append(f"{size}² {' / '.join(spans)}")
        on = " / ".join("one thread" if t == 1 else f"{t} threads" for t in counts)
        lines.append(f"| this build's solver against `{ab['base'][:7]}`, DOTmark-style pairs ({on}) | "
                     f"{'; '.join(parts)} (same process, min of {ab['repeats']} each) | solver A/B |")
    stip = load("stipples_envmaps", "py313") or load("stipples_envmaps", "py311")
    if stip:
        rows = [r for r in stip["rows"] if "step_ratio" in r]
        if rows:
            lines.append("| stippling (30 Lloyd iterations) | " + "; ".join(
                f"{r['step'].split(' (')[0].replace(' stipples', '').replace('^2', '²').replace('->', '→')} "
                f"{r['median']:.1f} s" for r in rows) +
                f"; a Lloyd step {min(r['step_ratio'] for r in rows):.0f}–{max(r['step_ratio'] for r in rows):.0f}× "
                "faster than a k-d tree over the pixels | stipples |")
    anchors = load("stipple_anchors", "py313") or load("stipple_anchors", "py311")
    if anchors:
        lines.append(anchor_summary(anchors["rows"]))
    col = load("colour", "py313") or load("colour", "py311")
    if col:
        rows = {r["method"]: r for r in col["rows"]}
        ours, ms = rows.get("ours, 16000 clusters"), rows.get("cluster colour (Morovic-Sun style), 3000 clusters")
        if ours and ms:
            lines.append(f"| colour transfer, {col['image']}, 16,000 clusters a side | {ours['seconds']:.1f} s, "
                         f"{ours['peak_mb'] / 1024:.1f} GB; {num(ours['distinct_colours'])} distinct colours "
                         f"(3,000-cluster replacement: {num(ms['distinct_colours'])}) | colour transfer |")
    app = load("applications", "py313") or load("applications", "py311")
    if app:
        ratios = [r["ratio"] for r in app["brdf"]["rows"]]
        half = [r for r in app["value_functions"]["rows"] if r["t"] == 0.5][0]
        lines.append(f"| BRDF (two brushed metals), W2 to the in-between model | {min(ratios):.2f}–{max(ratios):.2f}× "
                     f"lower than linear blending (the paper: up to 1.8×) | applications |")
        lines.append(f"| value functions, particles' score at t = ½ | ours {half['ours']:.1f} %, linear reward "
                     f"{half['linear_reward']:.1f} % of the reference | applications |")
    rob = load("robustness", "py313") or load("robustness", "py311")
    if rob:
        rows = {r["case"]: r for r in rob["rows"]}
        for case in ("10k sources at one point -> 10k random targets", "16 sources -> 200k random targets",
                     "a one-dot 256² image -> a 256² image", "30k sources on a tilted line -> 30k random targets"):
            if case in rows:
                lines.append(f"| {case} | {rows[case]['seconds']:.2f} s | what users bring |")
        big = [m for m in rob.get("memory", []) if m["n"] >= 1000000]
        if big:
            cert = ", certified over all 10¹² pairs" if big[0].get("certified") else ""
            lat = ((rob.get("memory_latency_ns") or {}).get("after") or {}).get("8192 KiB")
            state = f" (a load from 8 MiB took {lat:.0f} ns after the run; ~20 ns in a fast hour)" if lat else ""
            lines.append(f"| random masses, 1,000,000 a side | {big[0]['seconds']:.0f} s, {big[0]['peak_mb'] / 1024:.2f} GB "
                         f"peak{cert}{state} | what users bring |")
    return "\n".join(lines) + "\n\nFrom `bench/results/` (`make bench`); the tables behind each line are in " \
        "[docs/benchmarks.md](docs/benchmarks.md)."


TABLES = {BENCHMARKS: {"quality": quality_table, "transport": transport_table, "dotmark": dotmark_table,
                       "interpolate": interpolate_table, "render": render_table, "stipples": stipple_table,
                       "stipple_anchors": stipple_anchor_table,
                       "production": production_table, "robustness": robustness_table,
                       "moving_sky": moving_sky_table, "colour": colour_table,
                       "applications": applications_table, "native_ab": native_ab_table,
                       "native_ab_unlike": lambda: native_ab_table("native_ab_unlike")},
          README: {"summary": summary_table}}


def main():
    stale = []
    for page, tables in TABLES.items():
        text = open(page).read()
        new = text
        for name, make in tables.items():
            pattern = re.compile(rf"(<!-- bench:{name} -->\n)(?:.*?\n)?(<!-- /bench:{name} -->)", re.S)
            if not pattern.search(new):
                raise SystemExit(f"{page} has no <!-- bench:{name} --> ... <!-- /bench:{name} --> block")
            new = pattern.sub(lambda m: m.group(1) + make() + "\n" + m.group(2), new)
        if new != text:
            stale.append(page)
            if "--check" not in sys.argv:
                with open(page, "w") as fh:
                    fh.write(new)
    if "--check" in sys.argv and stale:
        raise SystemExit(f"benchmark tables differ from bench/results in {', '.join(stale)} (run bench/readme_tables.py)")
    if "--check" not in sys.argv:
        print("benchmark tables regenerated from bench/results")


if __name__ == "__main__":
    main()
