"""The reproduction report: a headline, the paper's claims judged on our plant (and our own
self-checks, counted apart), every scenario with its figure and a metrics table with units,
the paper's own drum model, the benchmark beyond the paper, the deviations and the versions.

One Markdown document is the source (``report.md``); ``report.html`` is the same document
rendered by Python-Markdown, with its figures embedded so that the file alone shows
everything.
"""

from __future__ import annotations

import base64
import html
import os
import re
import time
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

from .io import check_output_folder, output_folder, write_manifest, write_text
from .report_labels import GLOSSARY, METRIC_LABELS, PAPER_STARTUP, RUN_KEYS, RUN_NAMES
from .scenarios import BENCHMARK, PAPER_SCENARIOS, SCENARIOS, TRUST
from .scenarios.claims import Verdict, evaluate
from .scenarios.runner import ScenarioOutcome, run_scenario, software_versions


def deviations_text() -> str:
    """The project's list of deviations from the paper (docs/deviations.md)."""
    return (resources.files("batchstill") / "deviations.md").read_text(encoding="utf-8")


# -- report variants -------------------------------------------------------------------------

def level_retuned(scenario):
    """The scenario with the retuned drum level controller (docs/deviations.md)."""
    return replace(scenario, id=f"{scenario.id}_level_retuned", title=scenario.title + " [retuned level PI]",
                   control=replace(scenario.control, level="retuned"))


def ase_corrected(scenario):
    """The scenario with the holdup-corrected ASE drum predictor (``estimator.drum_term``)."""
    return replace(scenario, id=f"{scenario.id}_ase_corrected", title=scenario.title + " [holdup-corrected ASE]",
                   ase=replace(scenario.ase, drum_term="holdup_corrected"))


def paper_drum(scenario):
    """The scenario on the paper's own drum (eq. 19 literally, ``drum_model = "paper_eq19"``)
    with the paper's GMC-ASE and the paper's literal PI sign."""
    return replace(scenario, id=f"{scenario.id}_paper_drum", title=scenario.title + " [paper's eq. 19 drum]",
                   column=replace(scenario.column, drum_model="paper_eq19"),
                   control=replace(scenario.control, pi_direction="paper"), controllers=("gmc_ase", "pi"))


def _physical_sign_pi(ctx):
    """The physically signed PI (paper gains), for the paper-drum comparison."""
    from .control import OutputLimits, PIController

    c = ctx.scenario.control
    return PIController(gain=c.pi_gain, integral_time=c.pi_integral_time,
                        limits=OutputLimits(0.0, ctx.scenario.operation.reflux_max), direction=1,
                        name="pi_physical_sign"), None


@dataclass(frozen=True)
class Section:
    """A group of scenarios the report shows together."""

    key: str
    title: str
    intro: str
    scenarios: tuple
    extra_runs: dict | None = None


SUPPLEMENT_TEXT = ("The paper's level PI (K_cD = 1e-6, τ_D = 10 000 min) does not move the distillate "
                   "at all, so the drum drains or fills with every change of reflux or boil-up; the "
                   "paper nevertheless reports a drum holdup within ±0.5 %. These runs repeat three "
                   "experiments with our retuned level PI (K_cD = 0.5 mol/min per mol, τ_D = 20 min).")

PAPER_DRUM_TEXT = (
    "On our mass-consistent plant the drum obeys m_D x_D' = V_NT (y_NT − x_D): the reflux does not "
    "appear, and the paper's GMC (eq. 20), which inverts eq. 19, drives the reflux to zero. Here fig8–fig11 "
    "run on a plant whose drum obeys eq. 19 literally, x_D' = (V_NT y_NT − (R + D) x_D)/m_D with m_D from "
    "the total balance (`column.drum_model = \"paper_eq19\"`), with the paper's GMC–ASE and the paper's "
    "literal PI sign (K_c = −9997.5 with e = x_Dsp − x_D; `controller.pi_direction = \"paper\"`), and, "
    "for comparison, the physically signed PI (`pi_physical_sign`). This plant drops the x_D·ṁ_D term: "
    "it creates or destroys ethanol, and the amount is reported below.")

ASE_TEXT = (
    "The ASE's drum predictor (eq. 24) omits the same x_D·ṁ_D term as eq. 19, so while the drum holdup "
    "moves θ1 settles on V_NT y_NT − x_D ṁ_D instead of V_NT y_NT. These runs repeat fig3–fig7 with the "
    "predictor corrected from the measured holdup (`estimator.drum_term = \"holdup_corrected\"`): "
    "m_D x_D' = θ1 − (R + D) x_D − x_D ṁ_D; the claims are the paper's estimator claims.")

BENCHMARK_TEXT = (
    "A fair comparison on the physical plant: a level loop that holds the drum within the paper's ±0.5 % "
    "(the distillate follows the drum's material balance D = V_NT − R, trimmed by a level PI with "
    "K_cD = 1 mol/min per mol and τ_D = 5 min) and a reflux ceiling at the condensate, so that the "
    "drum-minimum limiter stays out of play; every controller on identical conditions. Runs: `gmc_ase` (the paper's law), `cgmc_ase` (the "
    "cascade GMC of docs/cgmc.md, which adds a top-tray thermometer), `pi` (the paper's gains, physical "
    "sign) and `pi_tuned` (tuned with the same optimiser, budget and objective as `cgmc_ase`: "
    "`batchstill tune pi_tuned` and `batchstill tune cgmc_ase`). The disturbance scenarios hold "
    "x_Dsp = 0.83 and judge errors from 155 min (after the approach from 0.869), 5 min before the "
    "disturbance.")


TRUST_TEXT = (
    "The benchmark's four scenarios are the tuner's training set. These are cases of the kinds a plant "
    "meets, on the same plant and loops, that no controller was tuned on: a top-tray thermometer reading "
    "0.3 K cold or warm from the start (a class-A Pt100 is within ±0.31 K at 80 °C), the same offset "
    "appearing at 160 min, a set-point ramp (0.87 → 0.83 over 30 min), the heat step under twice the noise "
    "and a measured change of the column pressure. A scenario with noise runs 20 noise seeds; its claims "
    "hold only where they hold at the median and at the 90th percentile (`over_seeds` in metrics.json). "
    "\"At a bound\" counts R = 0, R_max and total reflux.")


def sections() -> tuple[Section, ...]:
    paper = tuple(PAPER_SCENARIOS.values())
    return (
        Section("paper", "The paper's experiments", "", paper),
        Section("ase", "The ASE with its drum predictor corrected", ASE_TEXT,
                tuple(ase_corrected(SCENARIOS[s]) for s in ("fig3", "fig4", "fig5", "fig6", "fig7"))),
        Section("paper_drum", "On the paper's own drum model", PAPER_DRUM_TEXT,
                tuple(paper_drum(SCENARIOS[s]) for s in ("fig8", "fig9", "fig10", "fig11")),
                {"pi_physical_sign": _physical_sign_pi}),
        Section("benchmark", "Beyond the paper: a controller that works", BENCHMARK_TEXT, BENCHMARK),
        Section("trust", "Trust: cases no controller was tuned on", TRUST_TEXT, TRUST),
        Section("level", "Sensitivity: retuned level controller", SUPPLEMENT_TEXT,
                tuple(level_retuned(SCENARIOS[s]) for s in ("fig3", "fig5", "fig8"))),
    )


def _num(v, spec=".4g") -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, float):
        if v != v:
            return "—"
        if abs(v) >= 1e5 or (v != 0 and abs(v) < 1e-3):
            return f"{v:.3e}"
        return format(v, spec)
    return str(v)


def _cell(text) -> str:
    """A markdown table cell (pipes escaped)."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def _table(header, rows) -> list[str]:
    lines = ["| " + " | ".join(_cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(c) for c in r) + " |" for r in rows]
    return lines + [""]


# -- the document ------------------------------------------------------------------------------

@dataclass
class Entry:
    outcome: ScenarioOutcome
    seconds: float
    files: list


def _verdict_rows(verdicts: list[Verdict]):
    return [(v.claim.text, v.claim.paper, v.ours, f"**{v.label}**") for v in verdicts]


def _count(verdicts: list[Verdict]) -> tuple[int, int]:
    """(holding, decided) counts."""
    n_ok = sum(v.ok is True for v in verdicts)
    return n_ok, n_ok + sum(v.ok is False for v in verdicts)


def _metrics_table(oc: ScenarioOutcome) -> list[str]:
    m = oc.metrics
    if "startup" in m:
        rows = []
        for k, v in m["startup"].items():
            if isinstance(v, (int, float)) and k in METRIC_LABELS:
                label, unit = METRIC_LABELS[k]
                rows.append((label, unit, _num(PAPER_STARTUP.get(k)), _num(v)))
        for k, v in m.get("conservation", {}).items():
            label, unit = METRIC_LABELS[k]
            rows.append((label, unit, "—", f"{v:.1e}"))
        return _table(("metric", "unit", "paper", "ours"), rows)
    runs = m.get("runs", {})
    if not runs:
        return []
    names = list(runs)
    rows = []
    for k in RUN_KEYS:
        if not any(k in r for r in runs.values()):
            continue
        label, unit = METRIC_LABELS[k]
        fmt = (lambda v: f"{v:.1e}") if k.startswith("conservation") else _num
        rows.append((label, unit, "—") + tuple(fmt(runs[n].get(k)) for n in names))
    for k in ("Vy_rmse", "kB_rmse", "Vy_settle_min", "kB_settle_min"):
        if any("estimator" in r and r["estimator"].get(k) is not None for r in runs.values()):
            label, unit = METRIC_LABELS[k]
            rows.append((label, unit, "—") + tuple(_num(runs[n].get("estimator", {}).get(k)) if "estimator" in runs[n]
                                                   else "—" for n in names))
    a = oc.scenario.assessment_start
    note = [f"Error metrics from {a:g} min (`scenario.assessment_start`); the rest over the whole production.", ""] if a else []
    return note + _table(("metric", "unit", "paper") + tuple(RUN_NAMES.get(n, n) for n in names), rows)


def _scenario_md(entry: Entry) -> list[str]:
    oc = entry.outcome
    s = oc.scenario
    lines = [f"### {s.id}: {s.title}", "",
             f"Reference: {s.figure} of the paper. Run time {entry.seconds:.2f} s."
             + (f" **Ended early:** {oc.message}" if oc.message else ""), ""]
    for f in entry.files:
        if f.suffix in (".png", ".svg"):
            lines += [f"![{s.id}]({s.id}/{f.name})", ""]
    data = [f for f in entry.files if f.suffix in (".csv", ".json")]
    lines += ["Data: " + ", ".join(f"[{f.name}]({s.id}/{f.name})" for f in data), ""]
    lines += _metrics_table(oc)
    return lines


def _headline(results: dict[str, list[Entry]], verdicts: dict[str, list[Verdict]]) -> list[str]:
    def runs(sid, key="paper"):
        for e in results.get(key, []):
            if e.outcome.scenario.id == sid:
                return e.outcome.metrics.get("runs", {}), e.outcome.metrics
        return {}, {}

    paper_v = [v for v in verdicts.get("paper", []) if v.claim.kind == "paper"]
    lines = ["## Headline", ""]
    _, m2 = runs("fig2")
    st = m2.get("startup", {})
    r8, _ = runs("fig8")
    rd, _ = runs("fig8_paper_drum", "paper_drum")
    rb, _ = runs("servo", "benchmark")
    n_ok, n = _count(paper_v)
    text = f"**What reproduces.** {n_ok} of the paper's {n} claims reproduce on our plant"
    if n_ok:
        text += (f": the total-reflux startup (x_D = {_num(st.get('x_D_end'))} at t_p, steady state after "
                 f"{_num(st.get('steady_state_min'), '.0f')} min) and the adaptive estimator after the withdrawal "
                 "transient, under a large initialisation error and through the efficiency steps.")
    lines += [text + ".", ""] if not n_ok else [text, ""]
    if r8:
        text = (f"**What does not, and why.** The paper's GMC–ASE does not beat PI: on a mass-consistent plant its "
                f"law (eq. 20) drives the reflux to zero (fig8 ISE {_num(r8.get('gmc_ase', {}).get('ise'))} against "
                f"PI {_num(r8.get('pi', {}).get('ise'))}), because the drum model it inverts (eq. 19) drops the "
                "x_D·ṁ_D term, which gives the reflux the wrong sign.")
        if rd:
            eth = max(r["conservation_ethanol_rel_error"] for r in rd.values())
            text += (f" On a plant whose drum obeys eq. 19 literally the same law works (fig8 ISE "
                     f"{_num(rd.get('gmc_ase', {}).get('ise'))}) and so does the paper's literal PI sign, but that "
                     f"plant creates or destroys up to {100 * eth:.0f} % of the charge's ethanol.")
        lines += [text, ""]
    if rb:
        wins = [v for v in verdicts.get("benchmark", []) if v.claim.kind == "beyond"]
        w_ok, w_n = _count(wins)
        lines += [
            f"**What works instead.** The cascade `cgmc_ase` (docs/cgmc.md) holds {w_ok} of its {w_n} claims on the "
            f"physical plant with the drum held: servo ISE {_num(rb.get('cgmc_ase', {}).get('ise'))} against "
            f"{_num(rb.get('pi', {}).get('ise'))} for the paper's PI and {_num(rb.get('pi_tuned', {}).get('ise'))} "
            "for a PI tuned with the same optimiser, budget and objective; the section \"Beyond the paper\" "
            "gives every scenario.", ""]
    if verdicts.get("trust"):
        tv = [v for v in verdicts["trust"] if v.claim.kind == "beyond"]
        t_ok, t_n = _count(tv)
        lines += [f"**Where it is not yet to be trusted.** On {len(results['trust'])} cases that no controller was "
                  f"tuned on (thermometer offsets, a ramp, more noise, a pressure change) `cgmc_ase` holds {t_ok} of "
                  f"its {t_n} claims; the section \"Trust\" names the ones that fail.", ""]
    return lines


def build_markdown(results: dict[str, list[Entry]]) -> str:
    """The report as Markdown from the run entries of each section."""
    secs = {s.key: s for s in sections()}
    verdicts = {k: [v for e in es for v in evaluate(e.outcome)] for k, es in results.items()}
    lines = ["# batchstill reproduction of Jana (2007)", "",
             "A.K. Jana, *Synthesis of nonlinear adaptive controller for a batch distillation*, "
             "ISA Transactions 46 (2007) 49–57, doi:10.1016/j.isatra.2006.05.001. "
             "Every verdict below is decided by numbers measured on our rigorous plant.", ""]
    lines += _headline(results, verdicts)
    lines += ["## Contents", "", "[TOC]", "", "## Glossary", ""]
    lines += [f"- **{k}**: {v}" for k, v in GLOSSARY] + [""]
    pv = verdicts.get("paper", [])
    paper_claims = [v for v in pv if v.claim.kind == "paper"]
    checks = [v for k in verdicts for v in verdicts[k] if v.claim.kind == "self-check"]
    n_ok, n = _count(paper_claims)
    c_ok, c_n = _count(checks)
    lines += ["## The paper's claims", "",
              f"{n_ok} of the paper's {n} claims reproduce (our self-checks are counted apart, below).", ""]
    lines += _table(("claim", "paper", "ours", "verdict"), _verdict_rows(paper_claims))
    lines += ["## Our self-checks", "",
              f"Properties of our simulation, not claims of the paper: {c_ok} of {c_n} hold.", ""]
    lines += _table(("check", "criterion", "measured", "verdict"), _verdict_rows(checks))
    for key in ("paper", "ase", "paper_drum", "benchmark", "trust", "level"):
        if key not in results:
            continue
        sec = secs[key]
        lines += [f"## {sec.title}", ""]
        if sec.intro:
            lines += [sec.intro, ""]
        if key != "paper":
            sv = [v for v in verdicts[key] if v.claim.kind != "self-check"]
            if sv:
                lines += _table(("claim", "criterion", "ours", "verdict"), _verdict_rows(sv))
        if key in ("benchmark", "trust"):
            lines += _benchmark_summary(results[key])
        for e in results[key]:
            lines += _scenario_md(e)
    body = deviations_text().split("\n", 1)[1].strip()
    body = "\n".join("#" + ln if ln.startswith("## ") else ln for ln in body.splitlines())  # nest under this heading
    lines += ["## Deviations from the paper", "", body, ""]
    lines += ["## Software versions", ""] + _table(("package", "version"), list(software_versions().items()))
    return "\n".join(lines) + "\n"


def _benchmark_summary(entries: list[Entry]) -> list[str]:
    rows = []
    for e in entries:
        for name, r in e.outcome.metrics.get("runs", {}).items():
            over = r.get("over_seeds")
            seeds = "—" if over is None else f"{_num(over['median']['ise'])} / {_num(over['p90']['ise'])}"
            rows.append((e.outcome.scenario.id, RUN_NAMES.get(name, name), _num(r["ise"]), seeds, _num(r["iae"]),
                         _num(r["reflux_total_variation"], ".0f"), _num(r["time_at_bound_min"], ".1f"),
                         _num(r["reflux_swings"], "d"), _num(r["distillate_on_spec_mol"], ".0f"),
                         _num(r["distillate_at_spec_mol"], ".0f"),
                         _num(r["drum_holdup_range_pct"], ".2f")))
    return ["Summary (error metrics from `assessment_start` where a scenario sets one; a bound is R = 0, "
            "R_max or the condensate, total reflux):", ""] + _table(
        ("scenario", "run", "ISE [min]", "ISE median / p90 over seeds", "IAE [min]", "reflux TV [mol/min]",
         "at a bound [min]",
         "swings", "on spec [mol]", "in cuts at spec [mol]", "drum range [%]"), rows)


# -- HTML ----------------------------------------------------------------------------------------

_STYLE = ("body{font-family:system-ui,sans-serif;max-width:1150px;margin:auto;padding:1em;line-height:1.45}"
          "table{border-collapse:collapse;margin:0.5em 0;font-size:0.92em}td,th{border:1px solid #bbb;"
          "padding:3px 8px;vertical-align:top}th{background:#f0f0f0}img{max-width:100%}"
          "code{background:#f4f4f4;padding:0 3px}.toc{background:#fafafa;border:1px solid #ddd;padding:0.3em 1em}")


def markdown_to_html(md: str, base_dir: Path | None = None, *, title: str = "batchstill reproduction") -> str:
    """A self-contained HTML page of report Markdown ``md``: images under ``base_dir`` are
    embedded as data URIs, so that the file alone shows every figure."""
    import markdown

    body = markdown.markdown(md, extensions=["tables", "toc", "fenced_code", "sane_lists"],
                             extension_configs={"toc": {"toc_depth": "2-3"}}, output_format="html")

    def embed(m):
        src = html.unescape(m.group(2))
        if base_dir is None or src.startswith(("data:", "http:", "https:")):
            return m.group(0)
        path = (base_dir / src)
        if not path.is_file():
            return m.group(0)
        mime = {".png": "image/png", ".svg": "image/svg+xml"}.get(path.suffix)
        if mime is None:
            return m.group(0)
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        return f'{m.group(1)}data:{mime};base64,{data}{m.group(3)}'

    body = re.sub(r'(<img[^>]*\bsrc=")([^"]+)(")', embed, body)
    return ("<!doctype html><html lang='en'><head><meta charset='utf-8'>"
            f"<meta name='viewport' content='width=device-width, initial-scale=1'><title>{html.escape(title)}</title>"
            f"<style>{_STYLE}</style></head><body>\n{body}\n</body></html>\n")


# -- running ---------------------------------------------------------------------------------------

def reproduce_all(out_dir, *, integrator: str = "cvode", progress: bool = False,
                  scenario_ids: list[str] | None = None, supplements: bool = True, lock: bool = True,
                  figure_format: str = "png", workers: int | None = None) -> dict:
    """Run the scenarios (all by default) into ``out_dir/<id>/`` and write the report.

    With ``supplements`` the report's further sections run too: the paper's drum
    (``<id>_paper_drum``), the benchmark beyond the paper and the retuned level controller
    (``<id>_level_retuned``).  ``scenario_ids`` limits the paper's section (and the
    variants built on those scenarios) to these ids.

    The folder appears whole or not at all (:func:`batchstill.io.output_folder`); ``lock=False``
    when the caller holds its lock already.  ``figure_format`` ``"svg"`` or ``"pdf"`` writes the
    figures in that format (a PDF also as PNG, which the report shows).

    ``workers``: local processes that run the scenarios side by side (default: every core; 1:
    all in this process).  The report and every file are the same whatever the number (each
    scenario is computed alone, from its own configuration); see :func:`_run_plan`.

    Parameters
    ----------
    out_dir : str or path-like
        The output folder.
    integrator : {"cvode", "scipy"}
        The fast path or the reference.
    progress : bool
        Show progress bars.
    scenario_ids : list of str, optional
        The paper's scenarios to run (default: all).
    supplements : bool
        Also the report's further sections.
    lock : bool
        Take the folder's lock (False when the caller holds it).
    figure_format : {"png", "svg", "pdf"}
        The figures' format.
    workers : int, optional
        Local processes (default: every core).

    Returns
    -------
    dict
        The report's paths (``markdown``, ``html``), the scenarios that ``failed`` and the
        evaluated ``claims``.
    """
    from .parallel import check_worker_count

    check_worker_count(workers)
    out = check_output_folder(out_dir)
    ids = list(scenario_ids or PAPER_SCENARIOS)
    for sid in ids:
        if sid not in SCENARIOS:
            raise ValueError(f"unknown scenario {sid!r}; known scenarios: {', '.join(SCENARIOS)}")
    plan: list[tuple[str, object, dict | None]] = []
    for sec in sections():
        if sec.key == "paper":
            chosen = [SCENARIOS[s] for s in ids if s in PAPER_SCENARIOS]
        elif not supplements:
            continue
        elif sec.key in ("benchmark", "trust"):
            chosen = [s for s in sec.scenarios if scenario_ids is None or s.id in ids]
        else:
            chosen = [s for s in sec.scenarios if any(s.id.startswith(b + "_") for b in ids)]
        plan += [(sec.key, s, sec.extra_runs) for s in chosen]
    if not plan:
        raise ValueError("nothing to run: give at least one scenario")
    with output_folder(out, lock=lock, extra={"report": "report.html"}) as staging:
        results = _run_plan(plan, staging, integrator, progress, figure_format,
                            workers=int(workers) if workers is not None else (os.cpu_count() or 1))
        md = build_markdown(results)
        write_text(staging / "report.md", md)
        write_text(staging / "report.html", markdown_to_html(md, staging))
    entries = [e for es in results.values() for e in es]
    failed = [e.outcome.scenario.id for e in entries if not e.outcome.metrics.get("completed")]
    return {"markdown": out / "report.md", "html": out / "report.html", "failed": failed,
            "claims": [v for e in entries for v in evaluate(e.outcome)]}


#: The plan that forked workers run (set in the command's process before they are forked; a
#: worker receives only indices into it: the run factories of a plan need not be picklable).
_PLAN: list = []


def _run_entry(entry: tuple, staging: Path, integrator: str, figure_format: str):
    """Run a plan's entry ``(section, scenario, extra runs)`` and write its folder;
    ``(outcome, seconds, files)``."""
    _key, scn, extra = entry
    t0 = time.perf_counter()
    oc = run_scenario(scn, integrator=integrator, controllers=extra)
    seconds = time.perf_counter() - t0
    folder = staging / scn.id
    files = oc.write_into(folder, figure_format=figure_format, png_too=figure_format == "pdf")
    write_manifest(folder, {"scenario": scn.id})
    return oc, seconds, files


def _run_entry_in_worker(i: int, staging: Path, integrator: str, figure_format: str):
    """:func:`_run_entry` of entry ``i`` of :data:`_PLAN` in a forked worker: the outcome goes
    back without its time series and figures (written already; the report reads the metrics
    only)."""
    oc, seconds, files = _run_entry(_PLAN[i], staging, integrator, figure_format)
    return oc.metrics, oc.message, seconds, files


def _run_plan(plan, staging: Path, integrator: str, progress: bool, figure_format: str = "png", *,
              workers: int = 1) -> dict[str, list[Entry]]:
    """Run the plan's scenarios into ``staging/<id>/``: the entries by section, in plan order.

    With ``workers`` > 1 (and workers that can be forked: Linux, no other thread in this
    process), the entries run here up to the first with production runs, which loads the
    compiled kernels (the startup's and the closed loop's; on a first run after an install it
    compiles them, with the compile helper), then the others on ``workers`` forked processes,
    which inherit the kernels instead of each loading or compiling them (the
    sweep's pool: :func:`batchstill.sweep.forked_pool`; Ctrl-C reaches this process, which lets
    the scenarios being computed finish and stops).  The folder being staged, an interrupted or
    failed reproduction leaves nothing."""
    from .parallel import can_fork

    done: dict[int, Entry] = {}
    prog = None
    if progress:
        from rich.console import Console
        from rich.progress import Progress

        # no refresh thread: a process with a thread is not forked (the bar is refreshed here)
        prog = Progress(console=Console(stderr=True), transient=False, auto_refresh=False)
        prog.start()
        task = prog.add_task("reproducing", total=len(plan))

    def show(text: str | None = None, advance: int = 0) -> None:
        if prog is not None:
            prog.update(task, description=text or prog.tasks[0].description, advance=advance, refresh=True)

    try:
        left = list(range(len(plan)))
        warm = False  # a scenario with production runs has run here
        while left and not (warm and workers > 1 and len(left) > 1 and can_fork()):
            i = left.pop(0)
            show(f"running {plan[i][1].id}")
            done[i] = Entry(*_run_entry(plan[i], staging, integrator, figure_format))
            warm = warm or "runs" in done[i].outcome.metrics
            show(advance=1)
        if left:  # (no other thread runs here: forking needs that, so _PLAN is this call's alone)
            _PLAN[:] = plan
            try:
                _run_in_pool(left, min(workers, len(left)), staging, integrator, figure_format, done, show)
            finally:
                _PLAN.clear()
    finally:
        if prog is not None:
            prog.stop()
    results: dict[str, list[Entry]] = {}
    for i, (key, _scn, _extra) in enumerate(plan):
        results.setdefault(key, []).append(done[i])
    return results


def _run_in_pool(left, workers, staging, integrator, figure_format, done, show) -> None:
    """The entries ``left`` on ``workers`` forked processes, into ``done``.  On an error or an
    interrupt the scenarios being computed finish (their files are in the staging folder, which
    the caller removes) and the others are not started."""
    from concurrent.futures import FIRST_COMPLETED, wait

    from .parallel import forked_pool

    with forked_pool(workers, "the reproduction stops and nothing was written") as pool:
        futures = {pool.submit(_run_entry_in_worker, i, staging, integrator, figure_format): i for i in left}
        pending = set(futures)
        show(f"running on {workers} processes")
        while pending:
            ready, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            for fut in ready:
                metrics, message, seconds, files = fut.result()
                _key, scn, _extra = _PLAN[futures[fut]]
                done[futures[fut]] = Entry(ScenarioOutcome(scn, {}, metrics, {}, message), seconds, files)
                show(f"finished {scn.id} (on {workers} processes)", advance=1)
            show()
