"""Claims as declarations: what the paper says (or what we check), and the numbers that
decide it.

A claim names the metrics it reads (paths into a scenario's ``metrics.json``), how it
decides, and what kind of statement it is:

* ``"paper"``: a result of Jana (2007), judged on our plant;
* ``"self-check"``: a property of our own simulation (conservation, determinism), counted
  apart: it says nothing about the paper;
* ``"diagnostic"``: a statement about the paper's own drum model (``paper_eq19``);
* ``"beyond"``: a claim of the benchmark beyond the paper (docs/cgmc.md).

:func:`claims_for` gives the claims declared for a scenario id; :meth:`Claim.evaluate`
returns a :class:`Verdict` from the metrics.  The report only evaluates declarations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Literal

ClaimKind = Literal["paper", "self-check", "diagnostic", "beyond"]


@dataclass(frozen=True)
class Verdict:
    """The outcome of a claim: ``ok`` True (reproduced / holds), False, or None (not
    decidable, e.g. a run is missing), and the numbers that decided it."""

    claim: "Claim"
    ok: bool | None
    ours: str

    @property
    def label(self) -> str:
        if self.ok is None:
            return "n/a"
        if self.claim.kind == "paper":
            return "reproduced" if self.ok else "not reproduced"
        return "holds" if self.ok else "fails"


def get(metrics: dict, path: tuple):
    """``metrics[path[0]][path[1]]...`` or None where a key is missing."""
    v = metrics
    for k in path:
        if not isinstance(v, dict) or k not in v:
            return None
        v = v[k]
    return v


def _fmt(v, spec=".3g", unit="") -> str:
    if v is None:
        return "never"
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return format(v, spec) + unit


@dataclass(frozen=True)
class Claim:
    """A declared claim.

    Parameters
    ----------
    text : str
        The claim in words.
    paper : str
        What the paper says or the value it gives (or the criterion, for our own checks).
    kind : {"paper", "self-check", "diagnostic", "beyond"}
    decide : callable ``metrics -> (ok, ours)``
        Reads the metrics and returns the verdict and the numbers as text.
    """

    text: str
    paper: str
    kind: ClaimKind
    decide: Callable[[dict], tuple]

    def evaluate(self, metrics: dict) -> Verdict:
        try:
            ok, ours = self.decide(metrics)
        except (KeyError, TypeError, ZeroDivisionError):
            ok, ours = None, "not computed"
        return Verdict(self, ok, ours)


# -- building blocks ---------------------------------------------------------------------

def within(text, paper, path, target, tol, *, rel=False, spec=".4g", unit="", kind="paper") -> Claim:
    """``|value - target| <= tol`` (relative to ``target`` if ``rel``)."""

    def decide(m):
        v = get(m, path)
        if v is None:
            return None, "not computed"
        dev = abs(v - target) / abs(target) if rel else abs(v - target)
        return dev <= tol, _fmt(v, spec, unit)

    return Claim(text, paper, kind, decide)


def in_range(text, paper, path, low, high, *, spec=".0f", unit="", kind="paper", note="") -> Claim:
    def decide(m):
        v = get(m, path)
        return (v is not None and low <= v <= high), _fmt(v, spec, unit) + note

    return Claim(text, paper, kind, decide)


def less(text, paper, a: str, b: str, metric: str, *, kind="paper", spec=".3g", unit="",
         guard: Callable[[dict], str | None] | None = None) -> Claim:
    """Run ``a``'s ``metric`` below run ``b``'s; where both ran over several noise seeds
    (``over_seeds``), at the median and at the 90th percentile alike.  ``guard(metrics)`` may
    return a reason why a numerical win does not count (e.g. ``a`` sits at a bound): the claim
    then fails and says so."""

    def decide(m):
        va, vb = get(m, ("runs", a, metric)), get(m, ("runs", b, metric))
        if va is None or vb is None:
            return None, "run missing"
        ours = f"{a} {_fmt(va, spec, unit)}, {b} {_fmt(vb, spec, unit)}"
        ok = va < vb
        qa, qb = get(m, ("runs", a, "over_seeds")), get(m, ("runs", b, "over_seeds"))
        if qa is not None and qb is not None and metric in qa["median"]:
            parts, ok = [], True
            for q in ("median", "p90"):
                x, y = qa[q][metric], qb[q][metric]
                ok = ok and x < y
                parts.append(f"{q} {a} {_fmt(x, spec, unit)}, {b} {_fmt(y, spec, unit)}")
            ours = f"over {len(qa['seeds'])} seeds: " + "; ".join(parts)
        why = guard(m) if guard is not None else None
        if ok and why:
            return False, ours + f" (but {why})"
        return ok, ours

    return Claim(text, paper, kind, decide)


def at_bound_more_than_half(run: str, window_min: float):
    """Guard for "smoother": a controller parked at a reflux bound for more than half the
    window is not smoother, it is saturated."""

    def guard(m):
        t = get(m, ("runs", run, "time_at_bound_min"))
        if t is not None and t > 0.5 * window_min:
            return f"{run} sits at a reflux bound (0, R_max or total reflux) for {t:.0f} of {window_min:.0f} min"
        return None

    return guard


def conserved(sid: str, threshold: float = 1e-8) -> Claim:
    """Self-check: total and ethanol moles conserved in every run."""

    def decide(m):
        if "runs" in m:
            errs = [max(r["conservation_total_rel_error"], r["conservation_ethanol_rel_error"])
                    for r in m["runs"].values()]
        else:
            c = m["conservation"]
            errs = [c["total_rel_error"], c["ethanol_rel_error"]]
        worst = max(errs)
        return worst <= threshold, f"{worst:.1e}"

    exp = int(round(math.log10(threshold)))
    return Claim(f"{sid}: moles conserved in every run", f"≤ 1e{exp} relative", "self-check", decide)


def completes(sid: str) -> Claim:
    def decide(m):
        return bool(m.get("completed")), "yes" if m.get("completed") else (m.get("message") or "stopped")

    return Claim(f"{sid} runs to its end", "yes", "self-check", decide)


#: "Bounded": after the first minute of withdrawal (the switch transient the paper mentions),
#: the estimate stays within this fraction of the truth.
BOUNDED_REL = 0.5


def estimator_tracks(sid: str, quantity: str, label: str, refs_label: str, run: str = "open_loop") -> Claim:
    def decide(m):
        est = get(m, ("runs", run, "estimator"))
        each = [d["settle_min"] for d in est[f"{quantity}_settle_after_each"]]
        settled = all(v is not None for v in each)
        worst = est[f"{quantity}_max_rel_error_after_1min"]
        bounded = worst is not None and worst <= BOUNDED_REL
        ours = ("settles after " + ", ".join(_fmt(v, ".1f", " min") for v in each)
                + f"; largest error after the first minute {100 * (worst or 0):.0f} %; RMSE {est[f'{quantity}_rmse']:.3g}")
        return settled and bounded, ours

    return Claim(f"{sid}: ASE {label} stays bounded (within {100 * BOUNDED_REL:.0f} % after the first minute) "
                 f"and settles (5 %) after {refs_label}", "converges / tracks", "paper", decide)


def settles_within(sid: str, quantity: str, label: str, minutes: float, start: str) -> Claim:
    def decide(m):
        v = get(m, ("runs", "open_loop", "estimator", f"{quantity}_settle_after_each"))[0]["settle_min"]
        return v is not None and v <= minutes, _fmt(v, ".1f", " min")

    return Claim(f"{sid}: {label} estimate from {start} settles (5 %) within {minutes:.0f} min of t_p",
                 "fast convergence", "paper", decide)


def pi_hits_bound(sid: str, reflux_max: float, run: str = "pi") -> Claim:
    def decide(m):
        p = m["runs"][run]
        return (p["time_at_reflux_bound_min"] > 0 and p["reflux_max"] >= reflux_max - 1e-6,
                f"{p['time_at_reflux_bound_min']:.1f} min at a bound (max {p['reflux_max']:.0f})")

    return Claim(f"{sid}: PI reaches the reflux bound", f"yes ({reflux_max:.0f} mol/min)", "paper", decide)


# -- the declarations ------------------------------------------------------------------------

def _startup_claims(sid: str) -> tuple[Claim, ...]:
    s = ("startup",)
    return (
        within("x_D at the end of startup", "0.87 (± 0.01)", s + ("x_D_end",), 0.87, 0.01),
        in_range("startup needs almost 140 min to reach steady state", "~140 min (110-160)",
                 s + ("steady_state_min",), 110.0, 160.0, unit=" min",
                 note=" (first time after which |x_D - x_D(∞)| ≤ 0.005)"),
        within("V_NT·y_NT at t_p", "118.12 mol/min (± 15 %)", s + ("Vy_at_tp",), 118.12, 0.15, rel=True,
               spec=".2f", unit=" mol/min"),
        within("k_B at t_p", "2.395 (± 15 %)", s + ("kB_at_tp",), 2.395, 0.15, rel=True, spec=".3f"),
        conserved(sid),
    )


def _estimator_claims(sid: str, base: str) -> tuple[Claim, ...]:
    if base == "fig4":
        main = (settles_within(sid, "Vy", "V_NT·y_NT", 10, "80"), settles_within(sid, "kB", "k_B", 20, "1"))
    else:
        refs = "the start of withdrawal" if base == "fig3" else "t_p and each step"
        main = (estimator_tracks(sid, "Vy", "V_NT·y_NT", refs), estimator_tracks(sid, "kB", "k_B", refs))
    return main + (conserved(sid),)


def control_claims(sid: str, *, window_min: float, reflux_max: float, kind: ClaimKind = "paper",
                   smoother: bool = False, pi_bound: bool = False) -> tuple[Claim, ...]:
    """The paper's claims for a GMC-ASE vs PI comparison (fig8-fig11)."""
    out = [less(f"{sid}: GMC-ASE has lower ISE than PI", "GMC-ASE better", "gmc_ase", "pi", "ise", kind=kind),
           less(f"{sid}: GMC-ASE has lower IAE than PI", "GMC-ASE better", "gmc_ase", "pi", "iae", kind=kind)]
    if smoother:
        out.append(less(f"{sid}: GMC-ASE reflux smoother than PI (total variation)",
                        "PI chatters" if "11" in sid else "GMC-ASE smoother", "gmc_ase", "pi",
                        "reflux_total_variation", kind=kind, spec=".0f", unit=" mol/min",
                        guard=at_bound_more_than_half("gmc_ase", window_min)))
    if pi_bound:
        c = pi_hits_bound(sid, reflux_max)
        out.append(Claim(c.text, c.paper, kind, c.decide))
    return tuple(out)


def paper_drum_claims(sid: str, *, window_min: float, reflux_max: float) -> tuple[Claim, ...]:
    """The paper's claims again on the ``paper_eq19`` drum, and the mechanism behind them."""
    base = sid.removesuffix("_paper_drum")
    out = list(control_claims(sid, window_min=window_min, reflux_max=reflux_max, kind="diagnostic",
                              smoother=base in ("fig8", "fig11"), pi_bound=base == "fig8"))

    def sign(m):
        a, b = get(m, ("runs", "pi", "ise")), get(m, ("runs", "pi_physical_sign", "ise"))
        return (b / a >= 10.0), f"paper sign {a:.3g}, physical sign {b:.3g} ({b / a:.0f}x)"

    out.append(Claim(f"{sid}: the paper's PI sign holds x_D there, the physical sign fails (ISE ≥ 10x apart)",
                     "K_c = -9997.5 with e = x_Dsp - x_D", "diagnostic", sign))

    def ethanol(m):
        worst = max(r["conservation_ethanol_rel_error"] for r in m["runs"].values())
        return worst > 1e-6, f"{100 * worst:.1f} % of the charge's ethanol"

    out.append(Claim(f"{sid}: the paper_eq19 drum does not conserve ethanol", "(not discussed in the paper)",
                     "diagnostic", ethanol))
    return tuple(out)


#: The most swings of the reflux between its bounds that a controller may make and be no relay.
MAX_SWINGS = 10


def benchmark_claims(sid: str, *, window_min: float, noisy: bool) -> tuple[Claim, ...]:
    """The benchmark's claims for ``cgmc_ase`` (docs/cgmc.md)."""
    out = [less(f"{sid}: cgmc_ase has lower ISE than pi", "(beyond the paper)", "cgmc_ase", "pi", "ise", kind="beyond"),
           less(f"{sid}: cgmc_ase has lower ISE than pi_tuned", "(beyond the paper)", "cgmc_ase", "pi_tuned", "ise",
                kind="beyond"),
           less(f"{sid}: cgmc_ase has lower IAE than pi_tuned", "(beyond the paper)", "cgmc_ase", "pi_tuned", "iae",
                kind="beyond")]
    if noisy:
        out.append(less(f"{sid}: cgmc_ase reflux smoother than pi_tuned (total variation)", "(beyond the paper)",
                        "cgmc_ase", "pi_tuned", "reflux_total_variation", kind="beyond", spec=".0f", unit=" mol/min"))

    def parks(m):
        r = get(m, ("runs", "cgmc_ase"))
        over = r.get("over_seeds")
        t, n = (r["time_at_bound_min"], r["reflux_swings"]) if over is None else (
            over["p90"]["time_at_bound_min"], over["p90"]["reflux_swings"])
        where = "" if over is None else f"90th percentile over {len(over['seeds'])} seeds: "
        return t < 0.5 * window_min and n <= MAX_SWINGS, (
            f"{where}{t:.1f} of {window_min:.0f} min at a bound (0, R_max or total reflux), {n:.0f} swings "
            "between them")

    out.append(Claim(f"{sid}: cgmc_ase is no relay: less than half the production at a reflux bound (0, R_max "
                     f"or total reflux) and at most {MAX_SWINGS} swings between R = 0 and the top",
                     "(beyond the paper)", "beyond", parks))

    def held(m):
        worst = max(r["drum_at_minimum_min"] for r in m["runs"].values())
        rng = max(r["drum_holdup_range_pct"] for r in m["runs"].values())
        return worst == 0.0, f"drum at its minimum {worst:.1f} min; holdup range at most {rng:.2f} % of nominal"

    out.append(Claim(f"{sid}: the drum-minimum limiter stays out of play in every run", "drum held (paper: ± 0.5 %)",
                     "self-check", held))
    out.append(conserved(sid))
    return tuple(out)


#: Suffixes of report variants whose claims are their base scenario's.
VARIANT_SUFFIXES = ("_level_retuned", "_ase_corrected")


def claims_for(scenario) -> tuple[Claim, ...]:
    """The claims declared for ``scenario``, by its id (a report variant such as
    ``fig3_level_retuned`` gets its base scenario's; unknown ids: completion and
    conservation only)."""
    sid = scenario.id
    base = sid
    for suffix in VARIANT_SUFFIXES:
        base = base.removesuffix(suffix)
    window = scenario.t_end - scenario.operation.production_start
    rmax = scenario.operation.reflux_max
    if base == "fig2":
        return _startup_claims(sid)
    if base in ("fig3", "fig4", "fig5", "fig6", "fig7"):
        return _estimator_claims(sid, base)
    if base in ("fig8", "fig9", "fig10", "fig11"):
        return control_claims(sid, window_min=window, reflux_max=rmax, smoother=base in ("fig8", "fig11"),
                              pi_bound=base == "fig8") + (conserved(sid),)
    if base.endswith("_paper_drum"):
        return paper_drum_claims(sid, window_min=window, reflux_max=rmax)
    from .benchmark import BENCHMARK, TRUST

    if base in {s.id for s in BENCHMARK + TRUST}:
        return benchmark_claims(sid, window_min=window, noisy=scenario.schedule.noise.active)
    return (completes(sid), conserved(sid))


def evaluate(outcome) -> list[Verdict]:
    """Every declared claim of ``outcome`` evaluated (a run that ended early: that fact)."""
    m = outcome.metrics
    if not m.get("completed"):
        return [completes(outcome.scenario.id).evaluate(m)]
    return [c.evaluate(m) for c in claims_for(outcome.scenario)]
