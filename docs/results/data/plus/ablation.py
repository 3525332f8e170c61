"""The Soccer ablation table of docs/results/PLUS.md ("Ablation of the Soccer switches"): each
of the three Soccer switch groups of the `plus` presets alone, each left out, and all together,
against the reference preset, from final_success.csv (beside this script). The groups:

- `av`: `plus.alpha_visits = true`;
- `fz_ab5`: `plus.frozen_params = [[0, 1]]` with `initial_action_bisections = 5` (and
  `capacity.apt_nodes = 524288`), which only help together (PLUS.md, "Action resolution");
- `bb`: `plus.bootstrap_bonus = 0.3` (faded over `[5000, 10000]` in the presets, which changes
  nothing in 5 000 episodes).

Per row: final greedy success (mean ± population std over the 50 seeds), trials ending >= 0.6,
and paired Wilcoxon tests against the reference run and against all switches together (pearl
report's test:
scipy.stats.wilcoxon(ref, run, correction=True, method="auto"), zero differences dropped).
Needs scipy (1.17.1 gave the page's numbers):

    python3 docs/results/data/plus/ablation.py
"""

import collections
import csv
import pathlib
import statistics

from scipy.stats import wilcoxon

# (label, tag in final_success.csv) in the table's order.
ROWS = [
    ("reference", "ref"),
    ("`av` alone", "av"),
    ("`fz_ab5` alone", "fz_ab5"),
    ("`bb` alone", "bb0.3"),
    ("all but `av`", "plus_noav"),
    ("all but `fz_ab5`", "plus_nofz"),
    ("all but `bb`", "av_fz_ab5"),
    ("all (`plus`)", "av_fz_ab5_bb0.3"),
]
SETTINGS = [
    ("Soccer flexible", "soccer_flexible"),
    ("Soccer uniform", "soccer_uniform"),
    ("gym-goal flexible", "gymgoal_flexible"),
    ("gym-goal uniform", "gymgoal_uniform"),
]

runs = collections.defaultdict(dict)
with open(pathlib.Path(__file__).with_name("final_success.csv"), newline="") as f:
    for row in csv.DictReader(f):
        runs[row["run"]][int(row["trial"])] = float(row["final_success"])

def test(base, run):
    """`(mean of run - base, p)` over the seeds both have; p "identical" without differences."""
    trials = sorted(set(base) & set(run))
    a = [base[k] for k in trials]
    b = [run[k] for k in trials]
    diff = sum(y - x for x, y in zip(a, b)) / len(trials)
    if all(x == y for x, y in zip(a, b)):
        return f"{diff:+.3f}", "identical"
    return f"{diff:+.3f}", f"{wilcoxon(a, b, correction=True, method='auto').pvalue:.2g}"


print("| setting | switches | final | ≥ 0.6 | run − ref | p | run − all | p |")
print("|---|---|---|---:|---:|---:|---:|---:|")
for title, base in SETTINGS:
    ref = runs.get(f"{base}__ref")
    full = runs.get(f"{base}__{ROWS[-1][1]}")
    for i, (label, tag) in enumerate(ROWS):
        run = runs.get(f"{base}__{tag}")
        setting = title if i == 0 else ""
        if run is None:
            print(f"| {setting} | {label} | not run | | | | | |")
            continue
        xs = [run[k] for k in sorted(run)]
        cells = [f"{statistics.mean(xs):.3f} ± {statistics.pstdev(xs):.3f}", str(sum(x >= 0.6 for x in xs))]
        for other in (ref, full):
            cells += ["", ""] if other is None or other is run else list(test(other, run))
        print(f"| {setting} | {label} | " + " | ".join(cells) + " |")
