"""Paired Wilcoxon tests of every run in final_success.csv against the reference run of its
domain and variant (`<domain>_<variant>__ref` for a run `<domain>_<variant>__<tag>`), trials
paired by seed: the p-values of docs/results/PLUS.md. Domains: `soccer`, `office`,
`transport`, and `gymgoal` (Soccer with `env.soccer_variant = "gym-goal"`).

The test is pearl report's: scipy.stats.wilcoxon(ref, run, correction=True, method="auto")
(zero differences dropped). Needs scipy (1.17.1 gave the page's numbers):

    python3 docs/results/data/plus/paired.py
"""

import collections
import csv
import pathlib

from scipy.stats import wilcoxon

runs = collections.defaultdict(dict)
with open(pathlib.Path(__file__).with_name("final_success.csv"), newline="") as f:
    for row in csv.DictReader(f):
        runs[row["run"]][int(row["trial"])] = float(row["final_success"])

for name in sorted(runs):
    base = name.split("__")[0]
    if name.endswith("__ref"):
        continue
    ref = runs.get(f"{base}__ref")
    if ref is None:
        print(f"{name}: no reference run {base}__ref in the file")
        continue
    trials = sorted(set(ref) & set(runs[name]))
    a = [ref[k] for k in trials]
    b = [runs[name][k] for k in trials]
    mean = sum(x - y for x, y in zip(a, b)) / len(trials)
    if all(x == y for x, y in zip(a, b)):
        print(f"{name}: {len(trials)} pairs, identical")
        continue
    p = wilcoxon(a, b, correction=True, method="auto").pvalue
    print(f"{name}: {len(trials)} pairs, mean ref - run {mean:+.3f}, p = {p:.2g}")
