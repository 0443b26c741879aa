"""The force-control experiment's trials, one CSV row per executed grasp, and every figure reported
from them.

A row is one (seed, split, object, trial, policy, alpha): ``seed`` is the checkpoint's training
seed, ``split`` calibration or test (each its own force-test seed: the same objects, new poses and
instances), ``policy`` the force the grasp was given:

- ``predicted``: the force read from the image, x ``alpha``, to the fingertip force loop;
- ``median``: the training labels' median force, a constant, x ``alpha``, to the force loop;
- ``oracle``: the trial's own minimal holding set-point x the labels' safety factor, x ``alpha``;
- ``fixed95`` and ``limit``: force-limited closes without control (the force that holds 95% of the
  training grasps; the gripper's 40 N), ``alpha`` 1.

``setpoint_n`` is what the grasp was asked for (the loop's set-point, or the close's force limit),
``measured_n`` the mean force both pads measured while the lifted object hung still (empty if it
was never lifted), ``minimal_n`` the smallest set-point of the same force loop that held the object
without slipping (empty where none up to 40 N did), ``outcome`` the episode's (held, slipped,
dropped, collided; empty where no grasp was planned, so none was executed).

Which trials are compared: a trial enters the curves when a grasp was planned, that grasp kept the
object at ``fixed95`` (the placement holds, so a drop is the force's) and a minimal set-point was
found. The others are counted by reason, never given a force. Each calibrated policy's alpha is
the smallest of the grid whose drop rate over the calibration trials is at most ``DROP_TARGET``;
the test split is then read at that alpha, with the paper's FRR against the constant, intervals
from a cluster bootstrap (objects, then trials in them) and McNemar's test on the paired drops.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from ..errors import DataFormatError
from ..io._text import parse_number, read_utf8
from ..io.atomic import write_text_atomic
from ..sim.episodes import OUTCOMES, kept

SPLITS = ("calibration", "test")
POLICIES = ("predicted", "median", "oracle", "fixed95", "limit")
REGULATED = ("predicted", "median", "oracle")       # the policies run to a force-loop set-point, on the alpha grid
CALIBRATED = ("predicted", "median")                # each gets its own alpha from the calibration split
DROP_TARGET = 0.05                                  # the calibration's largest drop rate
BOOTSTRAP = 2000                                    # resamples of the cluster bootstrap
REASONS = {"not_planned": "no grasp planned", "placement": "placement lost at fixed95",
           "no_minimal": "no minimal set-point up to the limit", "curves": "in the curves"}


@dataclass(frozen=True)
class TrialFacts:
    """What every row of one trial shares."""

    seed: int
    split: str
    object: str
    trial: int
    planned: bool
    predicted_n: float | None
    minimal_n: float | None
    family_median_n: float | None


@dataclass(frozen=True)
class TrialRow(TrialFacts):
    """One grasp of a trial: a row of the trials CSV (its columns are these fields, in order)."""

    policy: str
    alpha: float
    setpoint_n: float | None
    measured_n: float | None
    outcome: str | None


COLUMNS = tuple(f.name for f in fields(TrialRow))
FACTS = tuple(f.name for f in fields(TrialFacts))


def _cell(x) -> str:
    if x is None:
        return ""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, (float, np.floating)):
        return repr(float(x))                         # the shortest text that reads back to the same float
    return str(int(x)) if isinstance(x, (int, np.integer)) else str(x)


def trials_csv_text(rows) -> str:
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in rows:
        w.writerow([_cell(getattr(r, c)) for c in COLUMNS])
    return out.getvalue()


def write_trials_csv(path, rows) -> Path:
    """Write the rows atomically (a temporary file, then a rename)."""
    write_text_atomic(path, trials_csv_text(rows))
    return Path(path)


def read_trials_csv(path) -> list[TrialRow]:
    """The rows of a trials CSV, each field checked; a bad one is a ``DataFormatError`` naming the
    file, the line and the column."""
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, "trials CSV not found")
    reader = csv.reader(io.StringIO(read_utf8(path)))
    header = next(reader, None)
    if header is None or tuple(header) != COLUMNS:
        raise DataFormatError(path, f"the header must be {','.join(COLUMNS)}, got {header}", line=1)
    rows = []
    for line, values in enumerate(reader, start=2):
        if not values:
            continue
        if len(values) != len(COLUMNS):
            raise DataFormatError(path, f"expected {len(COLUMNS)} fields, got {len(values)}", line=line)
        rows.append(_parse_row(path, line, dict(zip(COLUMNS, values))))
    return rows


def _parse_row(path, line, v: dict) -> TrialRow:
    def bad(column, expected):
        raise DataFormatError(path, f"column {column}: {v[column]!r} is not {expected}", line=line)

    def number(column, optional=True, positive=False):
        text = v[column].strip()
        if not text:
            return None if optional else bad(column, "a number")
        try:
            x = parse_number(text, allow_nan=False)
        except ValueError:
            bad(column, "a number")
        if x < 0 or (positive and x == 0):
            bad(column, "a finite number" + (" above 0" if positive else ", 0 or more"))
        return x

    def integer(column):
        if not v[column].strip().isdigit():
            bad(column, "a whole number, 0 or more")
        return int(v[column])

    def choice(column, options, optional=False):
        if optional and not v[column]:
            return None
        if v[column] not in options:
            bad(column, f"one of {', '.join(options)}")
        return v[column]

    planned = choice("planned", ("true", "false")) == "true"
    row = TrialRow(seed=integer("seed"), split=choice("split", SPLITS), object=v["object"].strip() or bad("object", "a name"),
                   trial=integer("trial"), planned=planned, predicted_n=number("predicted_n", positive=True),
                   minimal_n=number("minimal_n", positive=True), family_median_n=number("family_median_n", positive=True),
                   policy=choice("policy", POLICIES), alpha=number("alpha", optional=False, positive=True),
                   setpoint_n=number("setpoint_n", positive=True), measured_n=number("measured_n"),
                   outcome=choice("outcome", OUTCOMES, optional=True))
    if planned and row.outcome is None:
        bad("outcome", "an outcome (the trial planned a grasp, so it was executed)")
    if not planned and row.outcome is not None:
        bad("outcome", "empty (no grasp was planned, so none was executed)")
    return row


# ---- trials, from rows ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Trial(TrialFacts):
    """One trial's grasps: ``grasps[policy][alpha]`` is its row."""

    grasps: dict

    @property
    def status(self) -> str:
        """Why the trial is or is not in the curves (a key of ``REASONS``)."""
        if not self.planned:
            return "not_planned"
        fixed = self.grasps.get("fixed95", {}).get(1.0)
        if fixed is None or not kept(fixed.outcome):
            return "placement"
        return "no_minimal" if self.minimal_n is None else "curves"

    def grasp(self, policy: str, alpha: float = 1.0) -> TrialRow:
        try:
            return self.grasps[policy][alpha]
        except KeyError:
            raise KeyError(f"seed {self.seed}, {self.split} trial {self.object}/{self.trial}: no {policy} grasp at "
                           f"alpha {alpha:g}") from None


def group_trials(rows) -> list[Trial]:
    """The rows grouped by trial, in the order they came; the trial-level columns must agree."""
    trials: dict = {}
    for r in rows:
        facts = {k: getattr(r, k) for k in FACTS}
        key = (r.seed, r.split, r.object, r.trial)
        t = trials.get(key)
        if t is None:
            t = trials[key] = Trial(**facts, grasps={})
        elif any(getattr(t, k) != v for k, v in facts.items()):
            raise ValueError(f"seed {r.seed}, {r.split} trial {r.object}/{r.trial}: its rows disagree on "
                             f"{[k for k, v in facts.items() if getattr(t, k) != v]}")
        if r.alpha in t.grasps.setdefault(r.policy, {}):
            raise ValueError(f"seed {r.seed}, {r.split} trial {r.object}/{r.trial}: two {r.policy} rows at alpha {r.alpha:g}")
        t.grasps[r.policy][r.alpha] = r
    return list(trials.values())


def calibrate(trials: list[Trial], policy: str, alphas) -> dict:
    """The smallest alpha of the grid whose drop rate over the calibration trials in the curves is
    at most ``DROP_TARGET`` (``reached`` False and the largest alpha where none is). Only
    calibration trials are read: a test trial here is an error, not a silent mix."""
    if any(t.split != "calibration" for t in trials):
        raise ValueError("calibrate reads calibration trials only")
    curves = [t for t in trials if t.status == "curves"]
    rates = {a: _share(sum(not kept(t.grasp(policy, a).outcome) for t in curves), len(curves)) for a in alphas}
    meets = [a for a in alphas if rates[a] is not None and rates[a] <= DROP_TARGET]
    # no grid at all: no trial of the file entered the curves, so no policy ran scaled (alpha 1, not reached)
    return {"alpha": meets[0] if meets else max(alphas, default=1.0), "reached": bool(meets), "dropped_rates": rates,
            "trials": len(curves)}


def _share(hits, n):
    return hits / n if n else None


# ---- the cluster bootstrap ---------------------------------------------------------------------------
def bootstrap_weights(objects: list[str], n: int = BOOTSTRAP, seed: int = 0) -> np.ndarray:
    """Weights (n + 1, draws, trials) of a two-stage cluster bootstrap over ``objects`` (one entry
    per trial key): per resample, as many objects as there are, drawn with replacement, then that
    object's trials drawn with replacement (one draw's weights on its own trials only). Resample 0
    is the sample itself (every object once, every trial once): the point estimate."""
    names = sorted(set(objects))
    members = [np.flatnonzero(np.asarray(objects) == o) for o in names]
    rng = np.random.default_rng(seed)
    w = np.zeros((n + 1, len(names), len(objects)), dtype=np.float32)
    for d, m in enumerate(members):
        w[0, d, m] = 1
    for b in range(1, n + 1):
        for d, o in enumerate(rng.integers(len(names), size=len(names))):
            m = members[o]
            np.add.at(w[b, d], m[rng.integers(len(m), size=len(m))], 1)
    return w


def _ratio(num, den):
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1), np.nan)


def interval(values: np.ndarray) -> tuple:
    """The point estimate (resample 0) and the 95% percentile interval of the resamples."""
    point, rest = values[0], values[1:]
    rest = rest[np.isfinite(rest)]
    if not np.isfinite(point) or not len(rest):
        return (None, None, None)
    lo, hi = np.percentile(rest, [2.5, 97.5])
    return (float(point), float(lo), float(hi))


# ---- the analysis ---------------------------------------------------------------------------------------
@dataclass
class SeedArrays:
    """One seed's test trials at its calibrated alphas, as arrays over the common trial keys."""

    included: np.ndarray               # in the curves
    dropped: dict                      # policy -> bool array
    held: dict
    measured: dict                     # policy -> float array (nan: never lifted)
    setpoint: dict
    log_error_predicted: np.ndarray    # |log predicted - log(safety factor x minimal)|
    log_error_family: np.ndarray       # the same for the family's median training label


def _seed_arrays(trials: dict, keys: list, alpha: dict) -> SeedArrays:
    n = len(keys)
    inc = np.array([k in trials and trials[k].status == "curves" for k in keys])
    dropped, held = ({p: np.zeros(n, bool) for p in POLICIES} for _ in range(2))
    measured, setpoint = ({p: np.full(n, np.nan) for p in POLICIES} for _ in range(2))
    err_p, err_f = np.full(n, np.nan), np.full(n, np.nan)
    for i, k in enumerate(keys):
        if not inc[i]:
            continue
        t = trials[k]
        for p in POLICIES:
            g = t.grasp(p, alpha.get(p, 1.0))
            dropped[p][i], held[p][i] = not kept(g.outcome), g.outcome == "held"
            measured[p][i] = np.nan if g.measured_n is None else g.measured_n
            setpoint[p][i] = g.setpoint_n
        target = t.grasp("oracle", 1.0).setpoint_n            # the safety factor x the minimal set-point
        err_p[i] = abs(math.log(t.predicted_n) - math.log(target))
        if t.family_median_n:
            err_f[i] = abs(math.log(t.family_median_n) - math.log(target))
    return SeedArrays(inc, dropped, held, measured, setpoint, err_p, err_f)


def _statistics(a: SeedArrays, w: np.ndarray, objects: np.ndarray) -> dict:
    """Every figure of one seed under the bootstrap weights ``w`` (resamples, draws, trials): each
    an array over the resamples."""
    total = w.sum(axis=1)                                         # (resamples, trials)
    inc = a.included.astype(np.float32)
    n = total @ inc
    out = {}
    for p in POLICIES:
        out[f"dropped_rate_{p}"] = _ratio(total @ (inc * a.dropped[p]), n)
        h95 = inc * a.held["fixed95"]
        out[f"held_given_held_fixed95_{p}"] = _ratio(total @ (h95 * a.held[p]), total @ h95)
        lifted = inc * np.isfinite(a.measured[p])
        out[f"mean_setpoint_{p}"] = _ratio(total @ (inc * np.nan_to_num(a.setpoint[p])), n)
        out[f"mean_measured_{p}"] = _ratio(total @ (lifted * np.nan_to_num(a.measured[p])), total @ lifted)
    out["dropped_rate_difference"] = out["dropped_rate_predicted"] - out["dropped_rate_median"]
    # the paper's FRR against the constant: per object (per draw), 1 - mean measured force with the
    # prediction / with the constant, over the paired trials (both kept the object: the force that
    # held it, as the paper measures FQ on the hold); then over objects
    pair = inc * ~a.dropped["predicted"] * ~a.dropped["median"]
    m_p, m_c = np.nan_to_num(a.measured["predicted"]), np.nan_to_num(a.measured["median"])

    def frr(paired):
        per_draw = 1 - _ratio(w @ (paired * m_p), w @ (paired * m_c))   # (resamples, draws); nan: no paired trial
        defined = np.isfinite(per_draw)
        return _ratio(np.where(defined, per_draw, 0).sum(axis=1), defined.sum(axis=1).astype(float))
    out["frr"] = frr(pair)
    # the same over every trial both lifted, kept or not: how much the choice of pairs weighs
    out["frr_lifted"] = frr(inc * np.isfinite(a.measured["predicted"]) * np.isfinite(a.measured["median"]))
    with np.errstate(divide="ignore", invalid="ignore"):
        log_ratio = np.where(pair > 0, np.log(np.where(pair > 0, m_p, 1) / np.where(pair > 0, m_c, 1)), 0.0)
    out["geometric_mean_force_ratio"] = np.exp(_ratio(total @ (pair * log_ratio), total @ pair))
    both = inc * np.isfinite(a.log_error_predicted) * np.isfinite(a.log_error_family)
    for name, e in (("predicted", a.log_error_predicted), ("family", a.log_error_family)):
        out[f"log_error_{name}"] = _ratio(total @ (both * np.nan_to_num(e)), total @ both)
    out["log_error_difference"] = out["log_error_predicted"] - out["log_error_family"]
    return out


RATIOS = ("geometric_mean_force_ratio",)     # averaged over seeds geometrically


def _mcnemar(a: SeedArrays) -> dict:
    """Discordant pairs (prediction dropped and the constant kept: ``b``; the reverse: ``c``) and
    the exact two-sided McNemar p (a binomial test on them)."""
    from scipy.stats import binomtest
    inc = a.included
    b = int((inc & a.dropped["predicted"] & ~a.dropped["median"]).sum())
    c = int((inc & ~a.dropped["predicted"] & a.dropped["median"]).sum())
    return {"b": b, "c": c, "p": float(binomtest(b, b + c, 0.5).pvalue) if b + c else 1.0}


def analyse(rows, n_bootstrap: int = BOOTSTRAP) -> dict:
    """Everything the tables report, from the trial rows of one or more seeds."""
    trials = group_trials(rows)
    seeds = sorted({t.seed for t in trials})
    alphas = sorted({r.alpha for r in rows if r.policy in REGULATED})
    by: dict = {}                      # (seed, split) -> {(object, trial): Trial}
    for t in trials:
        by.setdefault((t.seed, t.split), {})[(t.object, t.trial)] = t
    counts = {}
    for (seed, split), ts in sorted(by.items()):
        c = {reason: sum(t.status == reason for t in ts.values()) for reason in REASONS}
        c["trials"] = len(ts)
        c["placement_kept_rate"] = _share(sum(t.planned and kept(t.grasp("fixed95").outcome) for t in ts.values()), len(ts))
        counts[(seed, split)] = c
    calibration = {}
    for seed in seeds:
        cal = list(by.get((seed, "calibration"), {}).values())
        calibration[seed] = {p: calibrate(cal, p, alphas) for p in CALIBRATED} if cal else None
    keys = sorted({k for (seed, split), ts in by.items() if split == "test" for k in ts})
    objects = np.array([k[0] for k in keys])
    w = bootstrap_weights(list(objects), n_bootstrap)
    per_seed, arrays = {}, {}
    for seed in seeds:
        if (seed, "test") not in by:
            continue
        chosen = {p: calibration[seed][p]["alpha"] if calibration[seed] else 1.0 for p in CALIBRATED}
        arrays[seed] = _seed_arrays(by[(seed, "test")], keys, chosen)
        per_seed[seed] = {"alpha": chosen, "stats": _statistics(arrays[seed], w, objects),
                          "mcnemar": _mcnemar(arrays[seed])}
    summary = {"seeds": seeds, "alphas": alphas, "counts": counts, "calibration": calibration,
               "test": {}, "objects": {}, "tradeoff": {}, "mcnemar": {}}
    for seed, r in per_seed.items():
        summary["test"][seed] = {k: interval(v) for k, v in r["stats"].items()}
        summary["mcnemar"][seed] = r["mcnemar"]
    if per_seed:
        names = per_seed[next(iter(per_seed))]["stats"].keys()
        # the seeds' mean; a ratio's is geometric (the mean of its logs)
        summary["test"]["mean"] = {
            k: interval(np.exp(np.mean(np.log([r["stats"][k] for r in per_seed.values()]), axis=0))
                        if k in RATIOS else np.mean([r["stats"][k] for r in per_seed.values()], axis=0))
            for k in names}
        # the seeds' discordant pairs, counted; no p: they are the same test instances three times over
        # (the median arm nearly the same grasps), so a McNemar test on the pooled pairs would overstate
        # the evidence. The cluster-bootstrap interval of the drop difference is the comparison.
        summary["mcnemar"]["mean"] = {**{x: sum(r["mcnemar"][x] for r in per_seed.values()) for x in ("b", "c")},
                                      "p": None}
        summary["alpha"] = {seed: r["alpha"] for seed, r in per_seed.items()}
        summary["objects"] = _per_object(arrays, objects)
        summary["tradeoff"] = _tradeoff(by, seeds, alphas)
    return summary


def _per_object(arrays: dict, objects: np.ndarray) -> dict:
    """Per object, pooled over the seeds: trials in the curves, the mean measured force with the
    prediction and with the constant on the paired trials (both kept it), their FRR (the mean of the
    seeds'), and the drops."""
    out = {}
    for o in sorted(set(objects)):
        m = objects == o
        frrs, mp, mc, n_pair = [], [], [], 0
        inc = drops_p = drops_c = 0
        for a in arrays.values():
            pair = m & a.included & ~a.dropped["predicted"] & ~a.dropped["median"]
            inc += int((m & a.included).sum())
            drops_p += int((m & a.included & a.dropped["predicted"]).sum())
            drops_c += int((m & a.included & a.dropped["median"]).sum())
            if pair.any():
                p, c = a.measured["predicted"][pair].mean(), a.measured["median"][pair].mean()
                frrs.append(1 - p / c)
                mp.append(p)
                mc.append(c)
                n_pair += int(pair.sum())
        out[o] = {"trials": inc, "paired": n_pair, "measured_predicted": float(np.mean(mp)) if mp else None,
                  "measured_median": float(np.mean(mc)) if mc else None, "frr": float(np.mean(frrs)) if frrs else None,
                  "drops_predicted": drops_p, "drops_median": drops_c}
    return out


def _tradeoff(by: dict, seeds: list, alphas: list) -> dict:
    """Per regulated policy and alpha, the mean over seeds of the test drop rate, mean set-point and
    mean measured force over each seed's trials in the curves."""
    out = {}
    for p in REGULATED:
        out[p] = {}
        for a in alphas:
            per = []
            for seed in seeds:
                ts = [t for t in by.get((seed, "test"), {}).values() if t.status == "curves" and a in t.grasps.get(p, {})]
                if not ts:
                    continue
                gs = [t.grasp(p, a) for t in ts]
                lifted = [g.measured_n for g in gs if g.measured_n is not None]
                per.append((np.mean([not kept(g.outcome) for g in gs]), np.mean([g.setpoint_n for g in gs]),
                            np.mean(lifted) if lifted else np.nan, len(gs)))
            if per:
                d, s, m, n = (np.array(x, dtype=float) for x in zip(*per))
                out[p][a] = {"dropped_rate": float(d.mean()), "mean_setpoint": float(s.mean()),
                             "mean_measured": float(np.nanmean(m)) if np.isfinite(m).any() else None,
                             "trials": int(n.sum())}
    return out


# ---- tables ---------------------------------------------------------------------------------------------
def _f(v, fmt="{:.2f}") -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt.format(v)


def _ci(triple, fmt="{:.2f}") -> str:
    point, lo, hi = triple
    return "–" if point is None else f"{fmt.format(point)} [{fmt.format(lo)}, {fmt.format(hi)}]"


def _pct(triple) -> str:
    return _ci(tuple(None if x is None else 100 * x for x in triple), "{:.1f}")


def _seeds(n: int) -> str:
    return f"{n} seed" + ("s" if n != 1 else "")


def _seed_name(seed, n: int) -> str:
    return f"**mean of {_seeds(n)}**" if seed == "mean" else f"seed {seed}"


def tables(summary: dict) -> str:
    """The experiment's report as Markdown: counts by reason, the calibration, the calibrated test
    per seed and their mean (with 95% cluster-bootstrap intervals), forces per policy, per object,
    the trade-off on the test split and the log-force error against the material alone."""
    seeds = summary["seeds"]
    n_seeds = len(summary["test"]) - ("mean" in summary["test"])
    lines = ["Trials by split, training seed and reason (a trial enters the curves when its grasp kept the object "
             "at `fixed95` and a minimal set-point was found; placement is the share of all trials kept at `fixed95`).",
             "", "| split | seed | trials | " + " | ".join(REASONS.values()) + " | placement (kept at fixed95) |",
             "|---|---|---|" + "---|" * (len(REASONS) + 1)]
    for (seed, split), c in sorted(summary["counts"].items(), key=lambda x: (SPLITS.index(x[0][1]), x[0][0])):
        lines.append(f"| {split} | {seed} | {c['trials']} | " + " | ".join(str(c[r]) for r in REASONS) +
                     f" | {_f(c['placement_kept_rate'], '{:.1%}')} |")
    alphas = summary["alphas"]
    lines += ["", f"Calibration: drop rate over the calibration trials in the curves at each alpha; the calibrated alpha "
              f"is the smallest with at most {DROP_TARGET:.0%} drops (`not reached`: none was, the largest is used).", "",
              "| policy | seed | " + " | ".join(f"alpha {a:g}" for a in alphas) + " | calibrated alpha |",
              "|---|---|" + "---|" * (len(alphas) + 1)]
    for seed in seeds:
        cal = summary["calibration"].get(seed)
        for p in CALIBRATED if cal else ():
            c = cal[p]
            lines.append(f"| {p} | {seed} | " + " | ".join(_f(c["dropped_rates"][a], "{:.1%}") for a in alphas) +
                         f" | {c['alpha']:g}{'' if c['reached'] else ' (not reached)'} |")
    if not summary["test"]:
        return "\n".join(lines) + "\n"
    lines += ["", "The test split at each policy's calibrated alpha (the oracle at alpha 1), per training seed and the "
              "mean of the seeds, with 95% intervals from a cluster bootstrap over objects, then trials in them "
              f"({BOOTSTRAP} resamples; for the mean, the same resample for every seed). FRR = 1 − measured force with "
              "the prediction / with the constant, per object over the paired trials (both kept it), then averaged over "
              "objects (the paper's Table 3): positive means the prediction held with less force; beside it the same "
              "over every trial both lifted, kept or dropped later. The geometric-mean "
              "ratio is the same comparison per trial (its mean over seeds geometric). Drops are percent of the trials "
              "in the curves; McNemar's p is on one seed's paired drops (discordant pairs b: only the prediction "
              "dropped, c: only the constant), and the mean row only counts the seeds' pairs: they are the same "
              "test instances three times, so a pooled test would overstate the evidence.", "",
              "| seed | alpha predicted / median | drops predicted (%) | drops median (%) | drops predicted − median "
              "(points) | McNemar b / c, p | FRR against the median | FRR, every trial both lifted | "
              "geometric-mean force ratio | drops oracle, alpha 1 (%) | held given held at fixed95, predicted |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for seed in [*summary["alpha"], "mean"]:
        s, mc = summary["test"][seed], summary["mcnemar"][seed]
        p_text = "–" if mc["p"] is None else f"{mc['p']:.3f}"
        alpha = " / ".join(f"{summary['alpha'][seed][p]:g}" for p in CALIBRATED) if seed != "mean" else ""
        lines.append(f"| {_seed_name(seed, n_seeds)} | {alpha} | {_pct(s['dropped_rate_predicted'])} | "
                     f"{_pct(s['dropped_rate_median'])} | {_pct(s['dropped_rate_difference'])} | {mc['b']} / {mc['c']}, "
                     f"{p_text} | {_ci(s['frr'], '{:.3f}')} | {_ci(s['frr_lifted'], '{:.3f}')} | "
                     f"{_ci(s['geometric_mean_force_ratio'], '{:.3f}')} | "
                     f"{_pct(s['dropped_rate_oracle'])} | {_ci(s['held_given_held_fixed95_predicted'])} |")
    mean = summary["test"]["mean"]
    lines += ["", f"Forces per policy on the test split, mean of {_seeds(n_seeds)}: the set-point asked for (the force "
              "limit for fixed95 and limit) and the force the pads measured while the lifted object hung still (over the "
              "trials that lifted it).", "",
              "| policy | mean set-point (N) | mean measured force (N) | drops (%) | held given held at fixed95 |",
              "|---|---|---|---|---|"]
    for p in POLICIES:
        lines.append(f"| {p} | {_ci(mean[f'mean_setpoint_{p}'])} | {_ci(mean[f'mean_measured_{p}'])} | "
                     f"{_pct(mean[f'dropped_rate_{p}'])} | {_ci(mean[f'held_given_held_fixed95_{p}'])} |")
    lines += ["", f"Per object on the test split, pooled over {_seeds(n_seeds)} at the calibrated alphas: trials in the "
              "curves, the mean measured force with the prediction and with the constant over the paired trials (both "
              "kept the object), FRR (the mean of the seeds'), and the drops.", "",
              "| object | trials in the curves | paired | measured predicted (N) | measured median (N) | FRR | "
              "drops predicted / median |", "|---|---|---|---|---|---|---|"]
    for o, r in summary["objects"].items():
        lines.append(f"| {o} | {r['trials']} | {r['paired']} | {_f(r['measured_predicted'])} | "
                     f"{_f(r['measured_median'])} | {_f(r['frr'], '{:.3f}')} | {r['drops_predicted']} / "
                     f"{r['drops_median']} |")
    lines += ["", f"Drops against force on the test split over the whole alpha grid (the trade-off; mean of "
              f"{_seeds(n_seeds)}): drop rate / mean set-point (N) / mean measured force (N, over the trials that lifted the object).", "",
              "| alpha | " + " | ".join(f"{p}: drops / set-point / measured" for p in REGULATED) + " |",
              "|---|" + "---|" * len(REGULATED)]
    for a in alphas:
        cells = []
        for p in REGULATED:
            r = summary["tradeoff"].get(p, {}).get(a)
            cells.append("–" if r is None else f"{r['dropped_rate']:.1%} / {r['mean_setpoint']:.2f} / "
                         f"{_f(r['mean_measured'])}")
        lines.append(f"| {a:g} | " + " | ".join(cells) + " |")
    lines += ["", "Force learning against what the material alone gives: per test trial in the curves, |log predicted "
              "− log (safety factor × minimal set-point)| and the same for the family's median training label; the "
              "difference is paired (below 0: the image told more than the material).", "",
              "| seed | log error, predicted | log error, family median | difference |", "|---|---|---|---|"]
    for seed in [*summary["alpha"], "mean"]:
        s = summary["test"][seed]
        lines.append(f"| {_seed_name(seed, n_seeds)} | {_ci(s['log_error_predicted'])} | "
                     f"{_ci(s['log_error_family'])} | {_ci(s['log_error_difference'])} |")
    return "\n".join(lines) + "\n"


def metrics(summary: dict) -> dict:
    """The summary as plain JSON data (keys as strings, intervals as [point, low, high])."""
    def plain(x):
        if isinstance(x, dict):
            return {(f"{k:g}" if isinstance(k, float) else str(k)): plain(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [plain(v) for v in x]
        if isinstance(x, (np.floating, np.integer, np.bool_)):
            return x.item()
        return x
    return plain({**summary, "counts": {f"{split}/{seed}": c for (seed, split), c in summary["counts"].items()}})


def report_from_csv(path) -> tuple[dict, str]:
    """The summary and the Markdown tables recomputed from a trials CSV."""
    summary = analyse(read_trials_csv(path))
    return summary, tables(summary)
