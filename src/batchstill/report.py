"""The reproduction report: every scenario, its figure, a metrics table, the paper's claims
marked reproduced or not with the numbers that decide it, the deviations and the versions."""

from __future__ import annotations

import html
import time
from dataclasses import replace
from importlib import resources
from pathlib import Path

from .io import write_text
from .scenarios import SCENARIOS
from .scenarios.runner import ScenarioOutcome, run_scenario, software_versions


def deviations_text() -> str:
    """The project's list of deviations from the paper (docs/deviations.md)."""
    return (resources.files("batchstill") / "deviations.md").read_text(encoding="utf-8")


def _claim(claim: str, paper: str, ours: str, ok: bool | None) -> dict:
    return {"claim": claim, "paper": paper, "ours": ours,
            "verdict": "n/a" if ok is None else ("reproduced" if ok else "not reproduced")}


def _fmt(v, spec=".3g", none="never", unit=""):
    return none if v is None else format(v, spec) + unit


#: "Bounded": after the first minute of withdrawal (the switch transient the paper mentions),
#: the estimate stays within this fraction of the truth.
BOUNDED_REL = 0.5


def _estimator_claims(sid: str, est: dict, refs_label: str) -> list[dict]:
    out = []
    for q, label in (("Vy", "V_NT·y_NT"), ("kB", "k_B")):
        each = [d["settle_min"] for d in est[f"{q}_settle_after_each"]]
        settled = all(v is not None for v in each)
        worst = est[f"{q}_max_rel_error_after_1min"]
        bounded = worst is not None and worst <= BOUNDED_REL
        out.append(_claim(f"{sid}: ASE {label} stays bounded (within {100 * BOUNDED_REL:.0f} % after the first "
                          f"minute) and settles (5 %) after {refs_label}", "converges / tracks",
                          "settles after " + ", ".join(_fmt(v, ".1f", unit=" min") for v in each)
                          + f"; largest error after the first minute {100 * worst:.0f} %; RMSE {est[f'{q}_rmse']:.3g}",
                          settled and bounded))
    return out


def claims_for(outcome: ScenarioOutcome) -> list[dict]:
    """The paper's claims that ``outcome`` decides, each with the numbers that decide it."""
    m = outcome.metrics
    scn = outcome.scenario
    sid = scn.id
    if not m.get("completed"):
        return [_claim(f"{sid} runs to its end", "yes", m.get("message") or "stopped", False)]
    out = []
    if scn.kind == "startup":
        s = m["startup"]
        ss = s["steady_state_min"]
        out.append(_claim("x_D at the end of startup", "0.87 (± 0.01)", f"{s['x_D_end']:.4f}",
                          abs(s["x_D_end"] - 0.87) <= 0.01))
        out.append(_claim("startup needs almost 140 min to reach steady state", "~140 min (110-160)",
                          "never" if ss is None else f"{ss:.0f} min ({s['steady_state_criterion']})",
                          ss is not None and 110 <= ss <= 160))
        out.append(_claim("V_NT·y_NT at t_p", "118.12 mol/min (± 15 %)", f"{s['Vy_at_tp']:.2f} mol/min",
                          abs(s["Vy_at_tp"] / 118.12 - 1) <= 0.15))
        out.append(_claim("k_B at t_p", "2.395 (± 15 %)", f"{s['kB_at_tp']:.3f}",
                          abs(s["kB_at_tp"] / 2.395 - 1) <= 0.15))
        c = m["conservation"]
        worst = max(c["total_rel_error"], c["ethanol_rel_error"])
        out.append(_claim(f"{sid}: moles conserved", "≤ 1e-8 relative", f"{worst:.1e}", worst <= 1e-8))
        return out
    runs = m["runs"]
    if scn.kind == "estimator":
        est = runs["open_loop"]["estimator"]
        if sid == "fig4":
            vs, ks = est["Vy_settle_after_each"][0]["settle_min"], est["kB_settle_after_each"][0]["settle_min"]
            out.append(_claim("fig4: V_NT·y_NT estimate from 80 settles (5 %) within 10 min of t_p",
                              "fast convergence", _fmt(vs, ".1f", unit=" min"), vs is not None and vs <= 10))
            out.append(_claim("fig4: k_B estimate from 1 settles (5 %) within 20 min of t_p",
                              "fast convergence", _fmt(ks, ".1f", unit=" min"), ks is not None and ks <= 20))
        else:
            label = "the start of withdrawal" if len(est["Vy_settle_after_each"]) == 1 else "t_p and each step"
            out += _estimator_claims(sid, est, label)
    else:
        g, p = runs.get("gmc_ase"), runs.get("pi")
        if g is not None and p is not None:
            out.append(_claim(f"{sid}: GMC-ASE has lower ISE than PI", "GMC-ASE better",
                              f"GMC-ASE {g['ise']:.3g}, PI {p['ise']:.3g}", g["ise"] < p["ise"]))
            out.append(_claim(f"{sid}: GMC-ASE has lower IAE than PI", "GMC-ASE better",
                              f"GMC-ASE {g['iae']:.3g}, PI {p['iae']:.3g}", g["iae"] < p["iae"]))
            if sid in ("fig8", "fig11"):
                note = ""
                if g["time_at_reflux_bound_min"] > 0.5 * (scn.t_end - scn.operation.production_start):
                    note = (f" (but GMC-ASE sits at a reflux bound for {g['time_at_reflux_bound_min']:.0f} of "
                            f"{scn.t_end - scn.operation.production_start:.0f} min)")
                out.append(_claim(f"{sid}: GMC-ASE reflux smoother than PI (total variation)",
                                  "PI chatters" if sid == "fig11" else "GMC-ASE smoother",
                                  f"GMC-ASE {g['reflux_total_variation']:.0f}, PI {p['reflux_total_variation']:.0f} mol/min"
                                  + note, g["reflux_total_variation"] < p["reflux_total_variation"]))
            if sid == "fig8":
                out.append(_claim("fig8: PI reaches the reflux bound", "yes (225 mol/min)",
                                  f"{p['time_at_reflux_bound_min']:.1f} min at a bound (max {p['reflux_max']:.0f})",
                                  p["time_at_reflux_bound_min"] > 0 and p["reflux_max"] >= scn.operation.reflux_max - 1e-6))
    worst = max(max(r["conservation_total_rel_error"], r["conservation_ethanol_rel_error"]) for r in runs.values())
    out.append(_claim(f"{sid}: moles conserved in every run", "≤ 1e-8 relative", f"{worst:.1e}", worst <= 1e-8))
    return out


def metrics_rows(outcome: ScenarioOutcome) -> list[tuple[str, ...]]:
    """Rows (run, metric, value) of the headline metrics of ``outcome``."""
    m = outcome.metrics
    rows = []
    for k, v in m.get("startup", {}).items():
        if isinstance(v, float):
            rows.append(("startup", k, f"{v:.5g}"))
    for k, v in m.get("conservation", {}).items():
        rows.append(("startup", k, f"{v:.2e}"))
    keys = ("ise", "iae", "max_abs_error", "reflux_total_variation", "time_at_reflux_bound_min",
            "drum_holdup_range_pct", "distillate_mol", "distillate_purity", "x_D_end",
            "conservation_total_rel_error", "conservation_ethanol_rel_error")
    for name, run in m.get("runs", {}).items():
        for k in keys:
            v = run[k]
            rows.append((name, k, f"{v:.3e}" if k.startswith("conservation") else f"{v:.4g}"))
        for k, v in run.get("estimator", {}).items():
            if not k.endswith("_each"):
                rows.append((name, k, _fmt(v, ".4g")))
    return rows


def level_retuned(scenario):
    """The scenario with the retuned drum level controller (docs/deviations.md)."""
    return replace(scenario, id=f"{scenario.id}_level_retuned", title=scenario.title + " [retuned level PI]",
                   control=replace(scenario.control, level="retuned"))


#: Sensitivity runs reported beside the paper's figures: (base scenario, variant).
SUPPLEMENTS = (("fig3", level_retuned), ("fig5", level_retuned), ("fig8", level_retuned))


def reproduce_all(out_dir, *, integrator: str = "cvode", progress: bool = False,
                  scenario_ids: list[str] | None = None, supplements: bool = True) -> dict:
    """Run the scenarios (all by default) into ``out_dir/<id>/`` and write the report.

    With ``supplements`` the sensitivity variants of :data:`SUPPLEMENTS` run too (into
    ``out_dir/<id>_<variant>/``) and get a section of their own.
    """
    out = Path(out_dir)
    ids = list(scenario_ids or SCENARIOS)
    for sid in ids:
        if sid not in SCENARIOS:
            raise ValueError(f"unknown scenario {sid!r}; known scenarios: {', '.join(SCENARIOS)}")
    todo = [SCENARIOS[sid] for sid in ids]
    n_main = len(todo)
    if supplements:
        todo += [variant(SCENARIOS[b]) for b, variant in SUPPLEMENTS if b in ids]
    outcomes, timings = [], {}
    prog = None
    if progress:
        from rich.progress import Progress

        from rich.console import Console

        prog = Progress(console=Console(stderr=True), transient=False)
        prog.start()
        task = prog.add_task("reproducing", total=len(todo))
    try:
        for scn in todo:
            sid = scn.id
            if prog is not None:
                prog.update(task, description=f"running {sid}")
            t0 = time.perf_counter()
            oc = run_scenario(scn, integrator=integrator)
            timings[sid] = time.perf_counter() - t0
            oc.write(out / sid)
            outcomes.append(oc)
            if prog is not None:
                prog.advance(task)
    finally:
        if prog is not None:
            prog.stop()
    main, extra = outcomes[:n_main], outcomes[n_main:]
    md_path = write_text(out / "report.md", _markdown(main, extra, timings))
    html_path = write_text(out / "report.html", _html(main, extra, timings))
    failed = [oc.scenario.id for oc in outcomes if not oc.metrics.get("completed")]
    return {"markdown": md_path, "html": html_path, "failed": failed,
            "claims": [c for oc in outcomes for c in claims_for(oc)]}


def _figure_names(oc: ScenarioOutcome) -> list[str]:
    return [f"{oc.scenario.id}.png"]


SUPPLEMENT_TEXT = ("The paper's level PI (K_cD = 1e-6, tau_D = 10 000 min) does not move the distillate "
                   "at all, so the drum drains or fills with every change of reflux or boil-up; the "
                   "paper nevertheless reports a drum holdup within ±0.5 %. These runs repeat three "
                   "experiments with our retuned level PI (K_cD = 0.5 mol/min per mol, tau_D = 20 min).")


def _scenario_md(oc, timings) -> list[str]:
    s = oc.scenario
    lines = [f"### {s.id} — {s.figure}: {s.title}", "",
             f"Run time {timings[s.id]:.2f} s. Files in `{s.id}/`."
             + (f" **Ended early:** {oc.message}" if oc.message else ""), ""]
    for f in _figure_names(oc):
        lines.append(f"![{s.id}]({s.id}/{f})")
    lines += ["", "| run | metric | value |", "|---|---|---|"]
    lines += [f"| {' | '.join(_cell(c) for c in r)} |" for r in metrics_rows(oc)]
    lines.append("")
    return lines


def _cell(text: str) -> str:
    """A markdown table cell (pipes escaped)."""
    return str(text).replace("|", "\\|")


def _claims_md(outcomes) -> list[str]:
    lines = ["| claim | paper | ours | verdict |", "|---|---|---|---|"]
    for oc in outcomes:
        for c in claims_for(oc):
            lines.append(f"| {_cell(c['claim'])} | {_cell(c['paper'])} | {_cell(c['ours'])} | **{c['verdict']}** |")
    return lines


def _markdown(outcomes, extra, timings) -> str:
    lines = ["# batchstill reproduction of Jana (2007)", "",
             "A.K. Jana, *Synthesis of nonlinear adaptive controller for a batch distillation*, "
             "ISA Transactions 46 (2007) 49–57.", "",
             "Every claim below is decided by numbers measured on our rigorous plant; see the "
             "deviations section for why some do not reproduce.", ""]
    lines += ["## Claims of the paper", ""] + _claims_md(outcomes)
    lines += ["", "## Scenarios", ""]
    for oc in outcomes:
        lines += _scenario_md(oc, timings)
    if extra:
        lines += ["## Sensitivity: retuned level controller", "", SUPPLEMENT_TEXT, ""] + _claims_md(extra) + [""]
        for oc in extra:
            lines += _scenario_md(oc, timings)
    body = deviations_text().split("\n", 1)[1].strip()
    body = "\n".join("#" + ln if ln.startswith("## ") else ln for ln in body.splitlines())  # nest under this heading
    lines += ["## Deviations from the paper", "", body, ""]
    lines += ["## Software versions", "", "| package | version |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in software_versions().items()]
    return "\n".join(lines) + "\n"


def _claims_html(outcomes) -> list[str]:
    e = html.escape
    parts = ["<table><tr><th>claim</th><th>paper</th><th>ours</th><th>verdict</th></tr>"]
    for oc in outcomes:
        for c in claims_for(oc):
            cls = "ok" if c["verdict"] == "reproduced" else "no"
            parts.append(f"<tr><td>{e(c['claim'])}</td><td>{e(c['paper'])}</td><td>{e(c['ours'])}</td>"
                         f"<td class='{cls}'><b>{e(c['verdict'])}</b></td></tr>")
    parts.append("</table>")
    return parts


def _scenario_html(oc, timings) -> list[str]:
    e = html.escape
    s = oc.scenario
    parts = [f"<h3>{e(s.id)} — {e(s.figure)}: {e(s.title)}</h3><p>Run time {timings[s.id]:.2f} s."
             + (f" <b>Ended early:</b> {e(oc.message)}" if oc.message else "") + "</p>"]
    for f in _figure_names(oc):
        parts.append(f"<img src='{e(s.id)}/{e(f)}' alt='{e(s.id)}'>")
    parts.append("<table><tr><th>run</th><th>metric</th><th>value</th></tr>")
    parts += ["<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in metrics_rows(oc)]
    parts.append("</table>")
    return parts


def _html(outcomes, extra, timings) -> str:
    e = html.escape
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>batchstill reproduction</title>",
             "<style>body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
             "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #bbb;padding:3px 8px}"
             ".ok{color:#070}.no{color:#b00}img{max-width:100%}pre{white-space:pre-wrap;background:#f6f6f6;padding:1em}</style>",
             "</head><body><h1>batchstill reproduction of Jana (2007)</h1>",
             "<p>A.K. Jana, <i>Synthesis of nonlinear adaptive controller for a batch distillation</i>, "
             "ISA Transactions 46 (2007) 49–57.</p><h2>Claims of the paper</h2>"]
    parts += _claims_html(outcomes)
    parts.append("<h2>Scenarios</h2>")
    for oc in outcomes:
        parts += _scenario_html(oc, timings)
    if extra:
        parts.append(f"<h2>Sensitivity: retuned level controller</h2><p>{e(SUPPLEMENT_TEXT)}</p>")
        parts += _claims_html(extra)
        for oc in extra:
            parts += _scenario_html(oc, timings)
    parts.append(f"<h2>Deviations from the paper</h2><pre>{e(deviations_text())}</pre>")
    parts.append("<h2>Software versions</h2><table>")
    parts += [f"<tr><td>{e(k)}</td><td>{e(str(v))}</td></tr>" for k, v in software_versions().items()]
    parts.append("</table></body></html>")
    return "\n".join(parts)
