"""What a report says: the project's performance targets (BENCHMARKS.md, "Definitions"),
as ratios of medians from one run on one device; the Markdown tables ``stylize bench``
prints (device, Table 1 and Fig. 5 tables, culling agreement, targets); and the JSON text a
report is saved as."""

from __future__ import annotations

import json
import statistics

from .paper import PAPER_TABLE1_MS, PAPER_TABLE1_SIZE
from .scenes import FLOOR, FULL_MODEL, VARIANT_NAMES, VARIANTS


def _index(rows: list[dict]) -> dict[tuple[str, str, bool], dict]:
    return {(r["scene"], r["variant"], r["culling"]): r for r in rows}


def _ratio_target(name: str, limit: float, cases: list[tuple[str, float]], at_most: bool = True,
                  note: str = "") -> dict:
    """A target over (where, ratio) cases: all ratios <= limit (or >= when not at_most)."""
    if not cases:
        return {"target": name, "limit": limit, "worst": None, "median": None, "where": "",
                "cases": 0, "pass": None, "note": note or "not measured in this run"}
    where, worst = (max if at_most else min)(cases, key=lambda c: c[1])
    passed = all((r <= limit) if at_most else (r >= limit) for _, r in cases)
    return {"target": name, "limit": limit, "worst": worst,
            "median": statistics.median(r for _, r in cases), "where": where,
            "cases": len(cases), "pass": passed, "note": note}


def evaluate_targets(report: dict) -> list[dict]:
    """The project's performance targets, as ratios of medians from this one run on one device."""
    rows = report["rows"]
    index = _index(rows)
    scenes = list(dict.fromkeys(r["scene"] for r in rows))

    def pairs(numerator: str, denominator: str, cullings=(False, True)):
        out = []
        for scene in scenes:
            for culling in cullings:
                a, b = index.get((scene, numerator, culling)), index.get((scene, denominator,
                                                                          culling))
                if a and b:
                    where = f"{scene}, culling {'on' if culling else 'off'}"
                    out.append((f"{where}, {numerator}/{denominator}",
                                a["ms_median"] / b["ms_median"]))
        return out

    targets = [
        _ratio_target("ours no slower than pavie (ours / pavie)", 1.0, pairs("ours", "pavie")),
        _ratio_target("filtering costs at most 1.5x (filtered / unfiltered)", 1.5,
                      pairs("ours_filtered", "ours")
                      + pairs("ours_partials_filtered", "ours_partials")),
        _ratio_target("partials add at most 1.3x (with / without slopes)", 1.3,
                      pairs("ours_partials", "ours")
                      + pairs("ours_partials_filtered", "ours_filtered")),
    ]
    culling_cases = []
    for variant in VARIANT_NAMES:
        off, on = index.get(("sparkles", variant, False)), index.get(("sparkles", variant, True))
        if off and on:
            culling_cases.append((f"sparkles, {variant}, off/on",
                                  off["ms_median"] / on["ms_median"]))
    targets.append(_ratio_target("culling makes sparkles at least 2x faster (off / on)", 2.0,
                                 culling_cases, at_most=False))
    agreement_cases = [(f"{a['scene']}, filter {a['filter']}, {key}", a[key])
                       for a in report["agreement"] for key in ("height", "albedo", "slope")]
    targets.append(_ratio_target("culled output within 1e-3 of the peak (max |diff| / peak)",
                                 1e-3, agreement_cases))
    floor_cases = []
    for r in rows:
        if r["variant"] != FLOOR and not r["culling"] and r["gaussians_per_kernel"] >= 4:
            floor_cases.append((f"{r['scene']}, {r['variant']}", r["ratio_to_floor"]))
    targets.append(_ratio_target("within 2x of floor, culling off, kernels of >= 4 Gaussians",
                                 2.0, floor_cases))
    paper_cases = []
    for scene, paper_ms in PAPER_TABLE1_MS.items():
        row = index.get((scene, FULL_MODEL, True))
        if row and (row["width"], row["height"]) == PAPER_TABLE1_SIZE:
            paper_cases.append((f"{scene}, {FULL_MODEL}, culling on",
                                paper_ms / row["ms_median"]))
    note = ""
    if report.get("software"):
        note = "a GPU target; this run is on a software rasterizer"
    elif not paper_cases:
        note = "needs the Table 1 scenes at 2048x2048"
    targets.append(_ratio_target("Table 1 at 2048^2 at least 5x faster than the paper's GTX 2080 "
                                 "(paper ms / ms)", 5.0, paper_cases, at_most=False, note=note))
    return targets


# -- text -----------------------------------------------------------------------------------
def _ms(value: float) -> str:
    return f"{value:.3g}" if value < 100 else f"{value:.0f}"


def format_report(report: dict) -> str:
    """Markdown: the device, the Table 1 and Fig. 5 tables, the agreement and the targets.

    Example:

    >>> from stylize.benchmark import bench_config, format_report, run_bench
    >>> config = bench_config(quick=True, sweep_size=(16, 8), sweep_kernels=(4,), scenes=(),
    ...                       variants=("ours",))
    >>> table = format_report(run_bench(renderer, config))
    >>> print(next(line for line in table.splitlines() if line.startswith("| sweep4")))
    | sweep4 | 16x8 | 4 | 36.0 | ... |
    """
    rows = report["rows"]
    index = _index(rows)
    variants = [v for v in VARIANT_NAMES if any(r["variant"] == v for r in rows)]
    lines = [
        f"- renderer: {report['renderer']} ({report['device'].get('version', '?')})",
        f"- timer: {report['timer']} ({report['timer_reason']}); median of {report['repeats']} "
        f"samples after {report['warmup']} warm-up draws, "
        + (f"each sample the time per draw of draws lasting at least {report['sample_ms']:g} ms"
           if report["sample_ms"] > 0 else "each sample one draw"),
        f"- date: {report['date']}",
    ]
    load = report.get("load_average") or [None, None]
    if load[0] is not None:
        lines.append(f"- load average (1 min) before / after: {load[0]} / {load[1]} on "
                     f"{report.get('cpu_count')} CPUs")
    if report.get("command"):
        lines.append(f"- command: `{report['command']}`")
    lines.append("")
    header = ("| scene | size | G/cell | G/px | evaluated/px (culled) | floor ms (filtered) | "
              + " | ".join(f"{v} off / on" for v in variants) + " |")
    for group, title in (("table1", "Table 1 scenes"), ("fig5", "Fig. 5 sweep")):
        scenes = list(dict.fromkeys(r["scene"] for r in rows if r["group"] == group))
        if not scenes:
            continue
        lines += [f"**{title}** (ms, median; culling off / on)", "", header,
                  "|" + " --- |" * (6 + len(variants))]
        for scene in scenes:
            floor = index[scene, FLOOR, False]
            culled = index.get((scene, variants[0], True)) if variants else None
            filtered_floor = next((index[scene, v.name, False]["floor_ms"] for v in VARIANTS
                                   if v.filter == "analytic" and (scene, v.name, False) in index),
                                  None)
            cells = [
                scene, f"{floor['width']}x{floor['height']}",
                str(floor["gaussians_per_kernel"] * floor["impulses_per_cell"]),
                f"{floor['gaussians_per_pixel']:.1f}",
                f"{culled['evaluated_per_pixel']:.1f}" if culled else "-",
                _ms(floor["ms_median"])
                + (f" ({_ms(filtered_floor)})" if filtered_floor is not None else ""),
            ]
            for v in variants:
                off, on = index.get((scene, v, False)), index.get((scene, v, True))
                cells.append(f"{_ms(off['ms_median'])} / {_ms(on['ms_median'])}"
                             if off and on else "-")
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["**Culling agreement** (max |culled - unculled| / peak)", "",
              "| scene | filter | height | albedo | slope |", "| --- | --- | --- | --- | --- |"]
    for a in report["agreement"]:
        lines.append(f"| {a['scene']} | {a['filter']} | {a['height']:.2e} | {a['albedo']:.2e} "
                     f"| {a['slope']:.2e} |")
    lines += ["", "**Targets** (ratios of medians, this run)", "",
              "| target | limit | worst | median | cases | where (worst) | pass |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for t in report["targets"]:
        worst = "-" if t["worst"] is None else f"{t['worst']:.3g}"
        median = "-" if t.get("median") is None else f"{t['median']:.3g}"
        verdict = {True: "yes", False: "no", None: "-"}[t["pass"]]
        if t["note"]:
            verdict += f" ({t['note']})"
        lines.append(f"| {t['target']} | {t['limit']:g} | {worst} | {median} | {t['cases']} "
                     f"| {t['where']} | {verdict} |")
    return "\n".join(lines) + "\n"




def report_json(report: dict) -> str:
    """The report as ``--json`` writes it (and :func:`~stylize.benchmark.plot.plot_from_report`
    reads it).

    Example:

    >>> import json
    >>> from stylize.benchmark import bench_config, report_json, run_bench
    >>> config = bench_config(quick=True, sweep_size=(16, 8), scenes=(), variants=("ours",))
    >>> saved = json.loads(report_json(run_bench(renderer, config)))
    >>> saved["command"]
    'stylize bench --size 16x8 --scene-size 64x64 --kernels 1,4,11 --scenes none ...'
    """
    return json.dumps(report, indent=1) + "\n"


def write_results(folder, rows: list[dict], table: str, started: float) -> None:
    """A measurement script's outputs: ``results.json`` (the rows) and ``results.md`` (its
    table) in ``folder``, and a line saying where they went and how long the run took
    (``started``: its ``time.perf_counter()``)."""
    import time
    from pathlib import Path

    folder = Path(folder)
    (folder / "results.json").write_text(json.dumps(rows, indent=2) + "\n")
    (folder / "results.md").write_text(table)
    print(f"wrote {folder / 'results.md'} ({time.perf_counter() - started:.0f} s)")
