"""The reproduction report: every scenario, its figure, a metrics table, the paper's claims
marked reproduced or not with the numbers that decide it, the deviations and the versions."""

from __future__ import annotations

import html
import time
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


def claims_for(outcome: ScenarioOutcome) -> list[dict]:
    """The paper's claims that ``outcome`` decides."""
    m = outcome.metrics
    sid = outcome.scenario.id
    if not m.get("completed"):
        return [_claim(f"{sid} runs to its end", "yes", m.get("message") or "stopped", False)]
    out = []
    if outcome.scenario.kind == "startup":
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
    out.append(_claim(f"{sid}: total and ethanol moles conserved", "≤ 1e-8 relative", f"{worst:.1e}", worst <= 1e-8))
    return out


def metrics_rows(outcome: ScenarioOutcome) -> list[tuple[str, str]]:
    """Flat (name, value) pairs of the headline metrics of ``outcome``."""
    m = outcome.metrics
    rows = []
    for k, v in m.get("startup", {}).items():
        if isinstance(v, float):
            rows.append((k, f"{v:.5g}"))
    for k, v in m["conservation"].items():
        rows.append((k, f"{v:.2e}"))
    return rows


def reproduce_all(out_dir, *, integrator: str = "cvode", progress: bool = False,
                  scenario_ids: list[str] | None = None) -> dict:
    """Run the scenarios (all by default) into ``out_dir/<id>/`` and write the report."""
    out = Path(out_dir)
    ids = list(scenario_ids or SCENARIOS)
    outcomes, timings = [], {}
    prog = None
    if progress:
        from rich.progress import Progress

        prog = Progress(transient=False)
        prog.start()
        task = prog.add_task("reproducing", total=len(ids))
    try:
        for sid in ids:
            if prog is not None:
                prog.update(task, description=f"running {sid}")
            t0 = time.perf_counter()
            oc = run_scenario(SCENARIOS[sid], integrator=integrator)
            timings[sid] = time.perf_counter() - t0
            oc.write(out / sid)
            outcomes.append(oc)
            if prog is not None:
                prog.advance(task)
    finally:
        if prog is not None:
            prog.stop()
    md = _markdown(outcomes, timings)
    md_path = write_text(out / "report.md", md)
    html_path = write_text(out / "report.html", _html(outcomes, timings))
    failed = [oc.scenario.id for oc in outcomes if not oc.metrics.get("completed")]
    return {"markdown": md_path, "html": html_path, "failed": failed,
            "claims": [c for oc in outcomes for c in claims_for(oc)]}


def _figure_names(oc: ScenarioOutcome) -> list[str]:
    return [f"{oc.scenario.id}.png"]


def _markdown(outcomes, timings) -> str:
    lines = ["# batchstill reproduction of Jana (2007)", "",
             "A.K. Jana, *Synthesis of nonlinear adaptive controller for a batch distillation*, "
             "ISA Transactions 46 (2007) 49–57.", ""]
    lines += ["## Claims of the paper", "", "| claim | paper | ours | verdict |", "|---|---|---|---|"]
    for oc in outcomes:
        for c in claims_for(oc):
            lines.append(f"| {c['claim']} | {c['paper']} | {c['ours']} | **{c['verdict']}** |")
    lines += ["", "## Scenarios", ""]
    for oc in outcomes:
        s = oc.scenario
        lines += [f"### {s.id} — {s.figure}: {s.title}", "",
                  f"Run time {timings[s.id]:.2f} s. Files in `{s.id}/`."
                  + (f" **Ended early:** {oc.message}" if oc.message else ""), ""]
        for f in _figure_names(oc):
            lines.append(f"![{s.id}]({s.id}/{f})")
        lines += ["", "| metric | value |", "|---|---|"]
        lines += [f"| {k} | {v} |" for k, v in metrics_rows(oc)]
        lines.append("")
    lines += ["## Deviations from the paper", "", deviations_text().split("\n", 1)[1].strip(), ""]
    lines += ["## Software versions", "", "| package | version |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in software_versions().items()]
    return "\n".join(lines) + "\n"


def _html(outcomes, timings) -> str:
    e = html.escape
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>batchstill reproduction</title>",
             "<style>body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
             "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #bbb;padding:3px 8px}"
             ".ok{color:#070}.no{color:#b00}img{max-width:100%}pre{white-space:pre-wrap;background:#f6f6f6;padding:1em}</style>",
             "</head><body><h1>batchstill reproduction of Jana (2007)</h1>",
             "<p>A.K. Jana, <i>Synthesis of nonlinear adaptive controller for a batch distillation</i>, "
             "ISA Transactions 46 (2007) 49–57.</p><h2>Claims of the paper</h2>",
             "<table><tr><th>claim</th><th>paper</th><th>ours</th><th>verdict</th></tr>"]
    for oc in outcomes:
        for c in claims_for(oc):
            cls = "ok" if c["verdict"] == "reproduced" else "no"
            parts.append(f"<tr><td>{e(c['claim'])}</td><td>{e(c['paper'])}</td><td>{e(c['ours'])}</td>"
                         f"<td class='{cls}'><b>{e(c['verdict'])}</b></td></tr>")
    parts.append("</table><h2>Scenarios</h2>")
    for oc in outcomes:
        s = oc.scenario
        parts.append(f"<h3>{e(s.id)} — {e(s.figure)}: {e(s.title)}</h3><p>Run time {timings[s.id]:.2f} s."
                     + (f" <b>Ended early:</b> {e(oc.message)}" if oc.message else "") + "</p>")
        for f in _figure_names(oc):
            parts.append(f"<img src='{e(s.id)}/{e(f)}' alt='{e(s.id)}'>")
        parts.append("<table><tr><th>metric</th><th>value</th></tr>")
        parts += [f"<tr><td>{e(k)}</td><td>{e(v)}</td></tr>" for k, v in metrics_rows(oc)]
        parts.append("</table>")
    parts.append(f"<h2>Deviations from the paper</h2><pre>{e(deviations_text())}</pre>")
    parts.append("<h2>Software versions</h2><table>")
    parts += [f"<tr><td>{e(k)}</td><td>{e(str(v))}</td></tr>" for k, v in software_versions().items()]
    parts.append("</table></body></html>")
    return "\n".join(parts)
