"""The tables of docs/results/PLUS.md, section "Averaged values for the greedy policy", from
greedy_evals.csv (beside this script): every run whose tag has a `ga<τ>` part
(`plus.greedy_average = τ`) against the same run without it, trials paired by seed
(`<domain>_<variant>__esc_ga0.02` against `__esc`, `__plus_ga0.02` against `__plus`,
`__ga0.02` against `__ref`, `__ho_esc_ga0.02` against `__ho_esc`).

Per run: the final greedy success (mean ± population std), the mean of each trial's best
evaluation, trials ending ≥ 0.9, falling trials (an evaluation more than 0.3 below the running
best after the trial first reached 0.9, as greedy.py counts them), the mean over all
evaluations. Tests, two-sided: the final success by the paired Wilcoxon signed-rank test
(scipy.stats.wilcoxon(base, run, correction=True, method="auto"), pearl report's test); the
falling trials by McNemar's exact test (a binomial test of the pairs where exactly one of the
two falls); each trial's largest fall after first reaching 0.9 (0 for a trial that never
reaches it) by the Wilcoxon test. Needs scipy:

    python3 docs/results/data/plus/averaged.py
"""

import collections
import csv
import pathlib
import re
import statistics

from scipy.stats import binomtest, wilcoxon

curves = collections.defaultdict(lambda: collections.defaultdict(list))
with open(pathlib.Path(__file__).with_name("greedy_evals.csv"), newline="") as f:
    for row in csv.DictReader(f):
        curves[row["run"]][int(row["trial"])].append(
            (int(row["episode"]), float(row["success_rate"]))
        )


def largest_fall(curve):
    """The largest drop below the running best after the curve first reached 0.9."""
    best, reached, fall = 0.0, False, 0.0
    for _, s in sorted(curve):
        if reached:
            fall = max(fall, best - s)
        best = max(best, s)
        reached |= best >= 0.9
    return fall


def summary(name):
    c = curves[name]
    final = {k: sorted(v)[-1][1] for k, v in c.items()}
    fall = {k: largest_fall(v) for k, v in c.items()}
    xs = list(final.values())
    every = [s for v in c.values() for _, s in v]
    return final, fall, {
        "trials": len(xs),
        "final": f"{statistics.fmean(xs):.3f} ± {statistics.pstdev(xs):.3f}",
        "best": f"{statistics.fmean(max(s for _, s in v) for v in c.values()):.3f}",
        "end>=0.9": sum(x >= 0.9 for x in xs),
        "falling": sum(x > 0.3 + 1e-12 for x in fall.values()),
        "mean_over_evals": f"{statistics.fmean(every):.3f}",
    }


def base_of(name):
    run, tag = name.split("__", 1)
    rest = re.sub(r"_?ga[0-9.]+$", "", tag)
    return f"{run}__{rest or 'ref'}"


for name in sorted(curves):
    if not re.search(r"(^|_)ga[0-9.]+$", name.split("__", 1)[1]):
        continue
    base = base_of(name)
    if base not in curves:
        print(name, "(no base run", base, "in the file)")
        continue
    f1, d1, s1 = summary(name)
    f0, d0, s0 = summary(base)
    ks = sorted(set(f0) & set(f1))
    a, b = [f0[k] for k in ks], [f1[k] for k in ks]
    p_final = "—" if a == b else f"{wilcoxon(a, b, correction=True, method='auto').pvalue:.2g}"
    only_base = sum(d0[k] > 0.3 + 1e-12 and not d1[k] > 0.3 + 1e-12 for k in ks)
    only_run = sum(d1[k] > 0.3 + 1e-12 and not d0[k] > 0.3 + 1e-12 for k in ks)
    p_falls = (
        "—"
        if only_base + only_run == 0
        else f"{binomtest(only_run, only_base + only_run, 0.5).pvalue:.2g}"
    )
    da, db = [d0[k] for k in ks], [d1[k] for k in ks]
    p_drop = "—" if da == db else f"{wilcoxon(da, db, correction=True, method='auto').pvalue:.2g}"
    print(
        f"{name} vs {base}: n={len(ks)}\n"
        f"  base {' '.join(f'{k}={v}' for k, v in s0.items())}\n"
        f"  run  {' '.join(f'{k}={v}' for k, v in s1.items())}\n"
        f"  final: run-base {statistics.fmean(y - x for x, y in zip(a, b)):+.3f}, p={p_final}; "
        f"falls: {only_base} only in base, {only_run} only in run, McNemar p={p_falls}; "
        f"largest fall: mean {statistics.fmean(da):.3f} -> {statistics.fmean(db):.3f}, p={p_drop}"
    )
