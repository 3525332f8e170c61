"""PLUS.md, "Where Soccer's policies lose": from soccer_first_soccer.csv and
soccer_first_gymgoal.csv (beside this script; `soccer_plans first` over the 50 policy.bin files
of the Soccer and gym-goal flexible plus presets), per file: the mean over the 50 policies of
their greedy success over the 15 start values of y, and of the best fixed first kick-to's
(each re-measured on fresh episodes), the range of the number of abstract states the 15 starts
fall in, a paired Wilcoxon test over the policies
(scipy.stats.wilcoxon(own, best_first, correction=True, method="auto")), and the two means per
start y. Needs scipy:

    python3 docs/results/data/plus/first.py
"""

import collections
import csv
import pathlib
import statistics

from scipy.stats import wilcoxon

HERE = pathlib.Path(__file__).parent

for name in ["soccer", "gymgoal"]:
    with open(HERE / f"soccer_first_{name}.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    own = collections.defaultdict(list)
    best = collections.defaultdict(list)
    by_y = collections.defaultdict(lambda: ([], []))
    for r in rows:
        own[r["trial"]].append(float(r["policy_success"]))
        best[r["trial"]].append(float(r["best_first_success"]))
        by_y[float(r["start_y"])][0].append(float(r["policy_success"]))
        by_y[float(r["start_y"])][1].append(float(r["best_first_success"]))
    leaves = collections.defaultdict(set)
    for r in rows:
        leaves[r["trial"]].add(r["start_leaf"])
    trials = sorted(own, key=int)
    counts = [len(leaves[t]) for t in trials]
    a = [statistics.fmean(own[t]) for t in trials]
    b = [statistics.fmean(best[t]) for t in trials]
    p = wilcoxon(a, b, correction=True, method="auto").pvalue
    print(
        f"{name}: {len(trials)} policies, own {statistics.fmean(a):.3f}, best first kick-to "
        f"{statistics.fmean(b):.3f} (higher in {sum(y > x for x, y in zip(a, b))}), Wilcoxon p {p:.2g}; "
        f"abstract states of the 15 starts {min(counts)}-{max(counts)} "
        f"(median {statistics.median(counts):g})"
    )
    print(
        "  y: "
        + " ".join(
            f"{y:g} {statistics.fmean(o):.2f}/{statistics.fmean(s):.2f}"
            for y, (o, s) in sorted(by_y.items())
        )
    )
