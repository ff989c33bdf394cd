"""The reproduction report: tables with intervals, the eight claims judged, CSV, LaTeX, plots.

Input is a `Results` value (what `wavego.eval.reproduce` collected); `write_report` writes
into one folder: ``report.md``, ``episodes.csv`` (one row per episode of every run),
``main_results.tex``, ``ablations.tex`` and PNG plots. Claims are judged on point estimates
over the paired episodes, each with the paired test beside it (exact McNemar for SR, paired
bootstrap for the rest), and a claim whose metric is undefined or whose methods did not run is
"cannot be judged", never "holds".
"""

from __future__ import annotations

import csv
import io
import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from wavego import paths
from wavego._atomic import write_text
from wavego.assembly import ABLATIONS, EVAL_SUITES, MAIN_METHODS, METHODS
from wavego.eval import figures
from wavego.eval.metrics import aggregate
from wavego.eval.stats import bootstrap_ci, holm, mcnemar_exact, pair_rows, paired_bootstrap

Rows = list[dict[str, Any]]
SUITE_LABEL = {"id": "ID", "scene_ood": "Scene-OOD", "dynamic_ood": "Dynamic-OOD"}


@dataclass
class Results:
    """Everything one reproduction produced (rows keyed by (suite, method))."""

    rows: dict[tuple[str, str], Rows]
    not_run: dict[str, str]  # method -> why
    settling: list[dict[str, Any]]
    cancellation: list[dict[str, Any]]  # per-probe dicts
    cancellation_summary: list[dict[str, Any]]
    long_episode: dict[str, Any] | None
    calibration: str | None  # relative link to the calibration report, None if missing
    sizes: dict[str, Any]
    timing: dict[str, float] = field(default_factory=dict)
    n_boot: int = 1000
    seed: int = 0
    # the main methods in the image-goal setting (no route memory), keyed like ``rows``
    image_rows: dict[tuple[str, str], Rows] = field(default_factory=dict)


CEILING = "oracle"  # the privileged reference predictor: a ceiling row, never in a claim

def _fmt(v: Any, nd: int = 1) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    return f"{float(v):.{nd}f}"


def _ci(ci: tuple[float, float] | None, nd: int = 1) -> str:
    return "" if ci is None else f" [{ci[0]:.{nd}f}, {ci[1]:.{nd}f}]"


class _Table:
    """Aggregates and intervals of every run, computed once."""

    def __init__(self, res: Results) -> None:
        self.res = res
        self.agg: dict[tuple[str, str], dict[str, Any]] = {}
        self.ci: dict[tuple[str, str], dict[str, Any]] = {}
        for i, (key, rows) in enumerate(sorted(res.rows.items())):
            self.agg[key] = aggregate(rows)
            self.ci[key] = bootstrap_ci(rows, np.random.default_rng([res.seed, 0xC1, i]),
                                        n_boot=res.n_boot)

    def has(self, suite: str, method: str) -> bool:
        return bool(self.res.rows.get((suite, method)))

    def get(self, suite: str, method: str, key: str) -> float | None:
        if not self.has(suite, method):
            return None
        v = self.agg[(suite, method)].get(key)
        return None if v is None else float(v)

    def cell(self, suite: str, method: str, key: str, nd: int = 1) -> str:
        if method in self.res.not_run:
            return "not run"
        if not self.has(suite, method):
            return "—"
        return _fmt(self.get(suite, method, key), nd) + _ci(self.ci[(suite, method)].get(key), nd)

    def events(self, suite: str, method: str) -> str:
        """What a reaction p95 rests on: its invalidation events and the episodes they came
        from (one episode in contact can hold them all; scripts/reaction_events.py)."""
        rows = self.res.rows.get((suite, method), [])
        n = sum(int(r["reaction_events"]) for r in rows)
        eps = sum(1 for r in rows if int(r["reaction_events"]) > 0)
        pre = sum(int(r["reaction_preempted"]) for r in rows)
        contact = sum(int(r["reaction_contact"]) for r in rows)
        return (f"{n} event{'s' if n != 1 else ''} in {eps} episode{'s' if eps != 1 else ''}, "
                f"{pre} pre-empted; {contact} in contact apart")

    def pooled(self, method: str) -> Rows:
        return [r for s in EVAL_SUITES for r in self.res.rows.get((s, method), [])]


# ------------------------------------------------------------------ tables


def main_table(t: _Table) -> tuple[list[str], list[list[str]]]:
    head = ["Method", "ID SR", "ID SPL", "Scene-OOD SR", "Dynamic-OOD SR", "Coll./100 m (all)"]
    body = []
    for m in MAIN_METHODS:
        pooled = t.pooled(m)
        if m in t.res.not_run:
            coll = "not run"
        elif pooled:
            ci = bootstrap_ci(pooled, np.random.default_rng([t.res.seed, 0xC2]),
                              n_boot=t.res.n_boot, keys=("coll_100m",))["coll_100m"]
            coll = _fmt(aggregate(pooled)["coll_100m"]) + _ci(ci)
        else:
            coll = "—"
        body.append([METHODS[m].label, t.cell("id", m, "sr"), t.cell("id", m, "spl"),
                     t.cell("scene_ood", m, "sr"), t.cell("dynamic_ood", m, "sr"), coll])
    if any(t.has(s, CEILING) for s in EVAL_SUITES):  # the executor's ceiling, not a method
        pooled = t.pooled(CEILING)
        coll = _fmt(aggregate(pooled)["coll_100m"]) if pooled else "—"
        body.append([f"*ceiling: {METHODS[CEILING].label} (same executor; not compared)*",
                     t.cell("id", CEILING, "sr"), t.cell("id", CEILING, "spl"),
                     t.cell("scene_ood", CEILING, "sr"), t.cell("dynamic_ood", CEILING, "sr"),
                     coll])
    return head, body


ABL_KEYS: tuple[tuple[str, str, int], ...] = (
    ("SR", "sr", 1), ("Coll./100 m", "coll_100m", 1), ("Cmd. variation", "cmd_variation", 3),
    ("Replans/100 m", "replans_100m", 1), ("Replans/min", "replans_min", 1),
    ("Reaction p95 (s)", "reaction_p95", 2))


def ablation_table(t: _Table) -> tuple[list[str], list[list[str]]]:
    head = ["Execution rule", "Interrupt", *[k[0] for k in ABL_KEYS]]
    body = []
    for label, m in ABLATIONS:
        intr = "yes" if METHODS[m].interruption else "no"
        body.append([label, intr, *[t.cell("id", m, key, nd) for _, key, nd in ABL_KEYS]])
    return head, body


def execution_table(t: _Table) -> tuple[list[str], list[list[str]]]:
    """Transitions, completion time, deadlocks: what the paper's tables leave out."""
    head = ["Suite", "Method", "n", "Transitions rejected", "dispatched", "failed",
            "Completion time (s, successes)", "Deadlocks", "Timeouts", "Reaction events",
            "pre-empted", "unanswered", "in contact (apart)"]
    body = []
    for (suite, m), a in sorted(t.agg.items()):
        body.append([suite, m, str(a["n"]), str(a["transitions_rejected"]),
                     str(a["transitions_dispatched"]), str(a["transitions_failed"]),
                     _fmt(a["completion_time"]), str(a["deadlocks"]), str(a["timeouts"]),
                     str(a["reaction_events"]), str(a["reaction_preempted"]),
                     str(a["reaction_unanswered"]), str(a["reaction_contact"])])
    return head, body


def markdown(head: Sequence[str], body: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "| " + " | ".join("---" for _ in head) + " |"]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines)


def latex(head: Sequence[str], body: Sequence[Sequence[str]], caption: str) -> str:
    def esc(s: str) -> str:
        return (s.replace("\\", "\\textbackslash{}").replace("&", "\\&").replace("%", "\\%")
                .replace("_", "\\_").replace("#", "\\#"))

    cols = "l" + "c" * (len(head) - 1)
    out = ["\\begin{table}[t]", "\\centering", f"\\caption{{{esc(caption)}}}",
           f"\\begin{{tabular}}{{{cols}}}", "\\toprule", " & ".join(esc(h) for h in head)
           + " \\\\", "\\midrule"]
    out += [" & ".join(esc(c) for c in row) + " \\\\" for row in body]
    out += ["\\bottomrule", "\\end{tabular}", "\\end{table}", ""]
    return "\n".join(out)


# ------------------------------------------------------------------ claims


ALPHA = 0.05  # family-wise level of each claim's paired tests (Holm)


@dataclass(frozen=True)
class Claim:
    """A claim judged on point estimates (``verdict``), with the paired tests behind it: a
    claim is a conjunction of its ``comparisons`` tests, so it is *significant* when every
    Holm-adjusted p is ≤ `ALPHA` (``holm_max_p`` ≤ `ALPHA`); None where it makes no test."""

    number: int
    text: str
    verdict: str  # "holds", "does not hold", "cannot be judged"
    evidence: str
    comparisons: int = 0
    holm_max_p: float | None = None

    @property
    def significant(self) -> bool | None:
        return None if self.holm_max_p is None else self.holm_max_p <= ALPHA


# a judge returns its verdict and evidence; `_paired` appends each test's p-value to ``ps``
Judge = Callable[[_Table, list[float]], tuple[bool | None, str]]


def _paired(t: _Table, suite: str, a: str, b: str, key: str, ps: list[float]) -> str:
    ra, rb = t.res.rows.get((suite, a), []), t.res.rows.get((suite, b), [])
    if not ra or not rb:
        return ""
    rng = np.random.default_rng([t.res.seed, 0xD0, len(key)])
    if key == "sr":
        pa, pb = pair_rows(ra, rb)
        mc = mcnemar_exact([bool(r["success"]) for r in pa], [bool(r["success"]) for r in pb])
        ps.append(mc.p_value)
        return f"McNemar b={mc.b} c={mc.c} p={mc.p_value:.3f}"
    d = paired_bootstrap(ra, rb, key, rng, n_boot=max(200, t.res.n_boot // 2))
    if d.diff is None:
        return ""
    if d.p_value is not None:
        ps.append(d.p_value)
    p = "n/a" if d.p_value is None else f"{d.p_value:.3f}"
    return f"Δ={d.diff:+.3f}{_ci(d.ci, 3)} p={p}"


def _available(t: _Table, methods: Sequence[str], suite: str) -> list[str]:
    return [m for m in methods if t.has(suite, m)]


def _claim1(t: _Table, ps: list[float]) -> tuple[bool | None, str]:
    parts, ok = [], True
    for s in EVAL_SUITES:
        ms = _available(t, MAIN_METHODS, s)
        if "wavego" not in ms or len(ms) < 2:
            return None, f"{s}: WAVE-Go or every baseline missing"
        best = max((m for m in ms if m != "wavego"), key=lambda m: t.get(s, m, "sr") or -1)
        w, b = t.get(s, "wavego", "sr"), t.get(s, best, "sr")
        ok &= w is not None and b is not None and w > b
        parts.append(f"{s} SR {_fmt(w)} vs best baseline {best} {_fmt(b)} "
                     f"({_paired(t, s, 'wavego', best, 'sr', ps)})")
    ms = _available(t, MAIN_METHODS, "id")
    best = max((m for m in ms if m != "wavego"), key=lambda m: t.get("id", m, "spl") or -1)
    w, b = t.get("id", "wavego", "spl"), t.get("id", best, "spl")
    ok &= w is not None and b is not None and w > b
    parts.append(f"ID SPL {_fmt(w)} vs {best} {_fmt(b)} "
                 f"({_paired(t, 'id', 'wavego', best, 'spl', ps)})")
    return ok, "; ".join(parts)


def _claim2(t: _Table, ps: list[float]) -> tuple[bool | None, str]:
    gains = {}
    for s in EVAL_SUITES:
        ms = [m for m in _available(t, MAIN_METHODS, s) if m != "wavego"]
        w = t.get(s, "wavego", "sr")
        if w is None or not ms:
            return None, f"{s}: missing runs"
        gains[s] = w - max(t.get(s, m, "sr") or 0.0 for m in ms)
    ok = gains["dynamic_ood"] > max(gains["id"], gains["scene_ood"])
    return ok, ", ".join(f"{s} gain {g:+.1f} pts" for s, g in gains.items())


def _claim3(t: _Table, ps: list[float]) -> tuple[bool | None, str]:
    ms = [m for m in MAIN_METHODS if t.pooled(m)]
    if "wavego" not in ms or len(ms) < 2:
        return None, "WAVE-Go or every baseline missing"
    coll = {m: aggregate(t.pooled(m))["coll_100m"] for m in ms}
    sr = {m: aggregate(t.pooled(m))["sr"] for m in ms}
    if any(v is None for v in coll.values()):
        return None, "a method travelled no distance: collisions/100 m undefined"
    others = [m for m in ms if m != "wavego"]
    fewest = all(coll["wavego"] < coll[m] for m in others)
    not_lower = all(sr["wavego"] >= sr[m] for m in others)
    txt = ", ".join(f"{m} {coll[m]:.2f}/100 m SR {sr[m]:.1f}" for m in ms)
    return fewest and not_lower, f"pooled over suites: {txt}"


def _cmp(t: _Table, a: str, b: str, checks: Sequence[tuple[str, str]],
         ps: list[float]) -> tuple[bool | None, str]:
    """a vs b on id: each (key, '>' or '<') must hold for a relative to b. Any defined check
    that fails decides "does not hold"; otherwise an undefined one leaves it undecided."""
    if not (t.has("id", a) and t.has("id", b)):
        return None, f"{a} or {b} did not run"
    parts, failed, undefined = [], False, False
    for key, rel in checks:
        va, vb = t.get("id", a, key), t.get("id", b, key)
        if va is None or vb is None:
            undefined = True
            part = (f"{key} {_fmt(va, 3)} vs {_fmt(vb, 3)} (undefined: no distance "
                    "travelled or no invalidation event)")
        else:
            good = va > vb if rel == ">" else va < vb
            failed |= not good
            part = (f"{key} {_fmt(va, 3)} vs {_fmt(vb, 3)} ({'ok' if good else 'no'}; "
                    f"{_paired(t, 'id', a, b, key, ps)})")
        if key == "reaction_p95":  # what each side's p95 rests on
            part += f" [{t.events('id', a)} vs {t.events('id', b)}]"
        parts.append(part)
    verdict = False if failed else (None if undefined else True)
    return verdict, f"{a} vs {b}: " + "; ".join(parts)


def _claim4(t: _Table, ps: list[float]) -> tuple[bool | None, str]:
    return _cmp(t, "fixed16", "fixed4", (("replans_100m", "<"), ("cmd_variation", "<"),
                                         ("sr", "<"), ("coll_100m", ">"),
                                         ("reaction_p95", ">")), ps)


def _claim5(t: _Table, ps: list[float]) -> tuple[bool | None, str]:
    ok, txt = _cmp(t, "wavego", "fixed4", (("sr", ">"), ("replans_100m", "<")), ps)
    r4, rw = t.get("id", "fixed4", "replans_100m"), t.get("id", "wavego", "replans_100m")
    p4, pw = t.get("id", "fixed4", "reaction_p95"), t.get("id", "wavego", "reaction_p95")
    if r4 and rw is not None:
        txt += f"; replans change {100 * (rw - r4) / r4:+.1f} % (paper −51.2 %)"
    if p4 is not None and pw is not None:
        txt += f"; reaction p95 change {pw - p4:+.2f} s (paper +0.03 s)"
    return ok, txt


def _claim6(t: _Table, ps: list[float]) -> tuple[bool | None, str]:
    checks = (("sr", ">"), ("coll_100m", "<"), ("replans_100m", "<"), ("reaction_p95", "<"))
    a_ok, a_txt = _cmp(t, "wavego", "entropy", checks, ps)
    b_ok, b_txt = _cmp(t, "wavego", "uncertainty", checks, ps)
    if a_ok is False or b_ok is False:
        return False, f"{a_txt} | {b_txt}"
    if a_ok is None or b_ok is None:
        return None, f"{a_txt} | {b_txt}"
    return True, f"{a_txt} | {b_txt}"


def _claim7(t: _Table, ps: list[float]) -> tuple[bool | None, str]:
    return _cmp(t, "wavego", "risk_nointerrupt", (("sr", ">"), ("coll_100m", "<"),
                                                   ("reaction_p95", "<"),
                                                   ("replans_100m", ">")), ps)


def _claim8(t: _Table, ps: list[float]) -> tuple[bool | None, str]:
    s = {(r["k"], r["interruption"]): r["mean_s"] for r in t.res.cancellation_summary}
    ks = sorted({k for k, _ in s})
    if not ks or any(s.get((k, True)) is None or s.get((k, False)) is None for k in ks):
        return None, "probes missing"
    on = [s[(k, True)] for k in ks]
    off = [s[(k, False)] for k in ks]
    tick = 0.02
    flat = max(on) - min(on) <= tick + 1e-9
    grows = off[-1] > off[0] + tick
    def show(vals: list[float]) -> str:
        return ", ".join(f"K={k}: {v:.3f}" for k, v in zip(ks, vals, strict=True))

    txt = (f"mean delay with interruption {show(on)} s; without {show(off)} s "
           "(paper without: 0.25, 0.65, 1.45)")
    return flat and grows, txt


CLAIMS: tuple[tuple[str, Judge], ...] = (
    ("WAVE-Go has the highest SR in all three conditions and the highest ID SPL.", _claim1),
    ("Its SR gain over the strongest baseline is largest under dynamic-OOD.", _claim2),
    ("It has the fewest collisions per 100 m, with SR not lower.", _claim3),
    ("Raising fixed K from 4 to 16 lowers replanning and command variation but lowers SR and "
     "raises collisions and reaction latency.", _claim4),
    ("Against fixed K=4, WAVE-Go raises SR while cutting replans per 100 m, with a small "
     "reaction-latency cost.", _claim5),
    ("WAVE-Go beats both single-cue selectors on SR, collisions, replanning and reaction "
     "latency.", _claim6),
    ("Interruption raises SR, cuts collisions and reaction p95, at the cost of more "
     "replanning.", _claim7),
    ("With interruption, cancellation delay no longer grows with K.", _claim8),
)


def judge_claims(t: _Table) -> list[Claim]:
    out = []
    for i, (text, fn) in enumerate(CLAIMS, start=1):
        ps: list[float] = []
        ok, ev = fn(t, ps)
        verdict = "cannot be judged" if ok is None else ("holds" if ok else "does not hold")
        out.append(Claim(i, text, verdict, ev, len(ps), max(holm(ps)) if ps else None))
    return out


def _tests_md(c: Claim) -> str:
    if c.holm_max_p is None:
        return "no paired test (a comparison of point estimates)"
    word = "significant" if c.significant else "not significant"
    return (f"{c.comparisons} paired test(s), a conjunction: largest Holm-adjusted p = "
            f"{c.holm_max_p:.3f}, {word} at α = {ALPHA}")


# ------------------------------------------------------------------ files


CSV_SKIP = ("latencies", "k_selected")


def episodes_csv(res: Results) -> str:
    rows = [r for key in sorted(res.rows) for r in res.rows[key]]
    if not rows:
        return ""
    cols = [c for c in rows[0] if c not in CSV_SKIP] + ["n_latencies", "k_selected"]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(cols)
    for r in rows:
        extra = {"n_latencies": len(r["latencies"]),
                 "k_selected": ";".join(f"{k}:{v}" for k, v in sorted(r["k_selected"].items()))}
        w.writerow([extra[c] if c in extra else r.get(c) for c in cols])
    return buf.getvalue()


def _plots(res: Results, t: _Table, out: Path) -> list[str]:
    points = [(m, float(a["replans_100m"]), float(a["sr"])) for (suite, m), a in
              sorted(t.agg.items()) if suite == "id" and a.get("replans_100m") is not None]
    figures.sr_vs_replans(points, out / "success_vs_replans.png")
    curves = [(m, [x for r in res.rows.get(("id", m), []) for x in r["latencies"]])
              for _, m in ABLATIONS]
    figures.reaction_cdf(curves, out / "reaction_cdf.png")
    figures.stopping(res.settling, res.cancellation_summary, out / "stopping.png")
    return ["success_vs_replans.png", "reaction_cdf.png", "stopping.png"]


def write_report(res: Results, out_dir: str | Path, header: str = "",
                 extra_figures: Sequence[str] = ()) -> Path:
    """Write every file of the report into ``out_dir``; returns the path of report.md."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = _Table(res)
    mh, mb = main_table(t)
    ah, ab = ablation_table(t)
    eh, eb = execution_table(t)
    write_text(out / "main_results.tex", latex(mh, mb, "Main results (95 % bootstrap CI)"))
    write_text(out / "ablations.tex", latex(ah, ab, "Execution-policy ablations on ID"))
    write_text(out / "episodes.csv", episodes_csv(res))
    figures = [*_plots(res, t, out), *extra_figures]
    claims = judge_claims(t)
    md = [header, "## Table main-results", "", markdown(mh, mb), "",
          "Cells: point estimate [95 % bootstrap CI over episodes]. Coll./100 m pools the three "
          "suites, as the paper gives one rate per method.", "",
          "## Table ablations (ID, one frozen predictor)", "", markdown(ah, ab), "",
          "## Execution outcomes the tables leave out", "", markdown(eh, eb), ""]
    if res.not_run:
        md += ["## Methods not run", ""]
        md += [f"- `{m}`: {why}" for m, why in sorted(res.not_run.items())]
        md += [""]
    md += _long_md(res.long_episode) + _stopping_md(res) + ["## Calibration report", ""]
    md += [f"See [{res.calibration}]({res.calibration})." if res.calibration else
           "Missing: no calibration report found (it comes from `wavego calibrate`, "
           f"{paths.RISK}/calibration.md); without the risk artifact the `risk` selector "
           "runs on the runner's hand-set heuristic risk estimator.", ""]
    if res.image_rows:
        ih, ib = main_table(_Table(replace(res, rows=res.image_rows, image_rows={})))
        write_text(out / "main_results_image.tex",
                   latex(ih, ib, "Main results, image-goal setting (95 % bootstrap CI)"))
        n_img = max(len(r) for r in res.image_rows.values())
        md += ["## Table main-results, image-goal setting (no route memory)", "",
               f"The same methods and checkpoints given the goal image alone (no prior "
               f"traversal, no next node): the first {n_img} episode"
               f"{'s' if n_img != 1 else ''} of each suite, paired "
               "with the route-memory runs above. Reported as it is; no claim is judged on "
               "it.", "", markdown(ih, ib), ""]
    md += ["## The claims of BENCHMARK.md", ""]
    md += [f"{c.number}. **{c.verdict}** — {c.text}  \n   {c.evidence}  \n   {_tests_md(c)}"
           for c in claims]
    md += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures] + [""]
    path = out / "report.md"
    write_text(path, "\n".join(md))
    return path


def _long_md(long: Mapping[str, Any] | None) -> list[str]:
    md = ["## Table real (our analogue: one long multi-goal episode)", ""]
    if long is None:
        return [*md, "Not run.", ""]
    if "error" in long:
        return [*md, f"Not run: {long['error']}", ""]
    md += [markdown(["Episode duration (s)", "Action-selection rounds", "Mean selection rate (Hz)",
                     "Goals reached", "Collisions", "Path (m)"],
                    [[f"{long['duration_s']:.3f}", str(long["rounds"]),
                      _fmt(long["rate_hz"], 4), f"{long['reached']}/{long['goals']}",
                      str(long["collisions"]), f"{long['path_length']:.1f}"]]), "",
           f"Method: predictor `{long['predictor']}`, selector `{long['selector']}`; simulated "
           "time, one scene, goals in sequence (paper: 297.891 s, 121 rounds, 0.4062 Hz on a "
           "real Go2-W).", ""]
    return md


def _stopping_md(res: Results) -> list[str]:
    md = ["## Stopping probes", "", "Settling after a zero command (true speed < 0.05 m/s):", "",
          markdown(["Commanded (m/s)", "Speed at zero command (m/s)", "Settling delay (s)"],
                   [[f"{s['commanded']:.2f}", f"{s['speed_at_zero']:.3f}",
                     _fmt(s["settling_s"], 2)] for s in res.settling]), "",
          f"Settling range {_range(res.settling)} s, "
          f"{'longer' if _grows(res.settling) else 'not consistently longer'} at higher "
          "commanded speed (paper: 1.38–2.26 s over nine trials, longer at higher speed).", "",
          f"Cancellation delay over {res.sizes.get('probes', '?')} scheduled-invalidation probes "
          "per (K, interruption); a pre-empted probe (the runtime's inflated swept check "
          "cancelled before ground truth judged the prefix invalid) counts as delay 0:", "",
          markdown(["K", "Interrupt", "Probes", "Invalidations seen", "Pre-empted", "Missed",
                    "Mean delay (s)", "Mean over seen (s)", "Max (s)"],
                   [[str(r["k"]), "yes" if r["interruption"] else "no", str(r["n"]),
                     str(r["events"]), str(r["preempted"]), str(r["missed"]),
                     _fmt(r["mean_s"], 3), _fmt(r["mean_events_s"], 3), _fmt(r["max_s"], 3)]
                    for r in res.cancellation_summary]), ""]
    return md


def _settled(settling: Sequence[Mapping[str, Any]]) -> list[tuple[float, float]]:
    return sorted((float(s["commanded"]), float(s["settling_s"])) for s in settling
                  if s["settling_s"] is not None)


def _range(settling: Sequence[Mapping[str, Any]]) -> str:
    got = [v for _, v in _settled(settling)]
    return "n/a" if not got else f"{min(got):.2f}–{max(got):.2f}"


def _grows(settling: Sequence[Mapping[str, Any]]) -> bool:
    got = _settled(settling)
    return len(got) > 1 and got[-1][1] > got[0][1] and all(
        b[1] >= a[1] - 0.02 for a, b in itertools.pairwise(got))
