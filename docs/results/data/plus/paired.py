"""Paired Wilcoxon tests of every run in final_success.csv against a base run of its domain and
variant, trials paired by seed: the p-values of docs/results/PLUS.md. Domains: `soccer`,
`office`, `transport`, and `gymgoal` (Soccer with `env.soccer_variant = "gym-goal"`).

Without an argument the base of a run `<domain>_<variant>__<tag>` is the reference run
`<domain>_<variant>__ref`, except for a held-out run (tag `ho_<x>`, seeds 50-99), whose base is
`<domain>_<variant>__ho_fz` (those seeds without `plus.bootstrap_bonus`). With an argument TAG
the base of every run is `<domain>_<variant>__TAG` (e.g. `av_fz_ab5`, the Soccer `plus` preset
before `plus.bootstrap_bonus`); runs without such a base are skipped silently then.

The test is pearl report's: scipy.stats.wilcoxon(base, run, correction=True, method="auto")
(zero differences dropped). Needs scipy (1.17.1 gave the page's numbers):

    python3 docs/results/data/plus/paired.py [TAG]

With pairs of arguments, `RUN BASE [RUN BASE ...]`, it tests those runs against those bases as
one experiment, each pair's trials paired by seed and the pairs' seeds pooled (e.g. seeds 0-49
and 50-99 together):

    python3 docs/results/data/plus/paired.py soccer_flexible__plus_guard \
        soccer_flexible__av_fz_ab5_bb0.3 soccer_flexible__ho_plus_guard soccer_flexible__ho_plus
"""

import collections
import csv
import pathlib
import sys

from scipy.stats import wilcoxon

args = sys.argv[1:]
if (len(args) > 1 and len(args) % 2) or any(a.startswith("-") for a in args):
    sys.exit(__doc__)
base_tag = args[0] if len(args) == 1 else None

runs = collections.defaultdict(dict)
with open(pathlib.Path(__file__).with_name("final_success.csv"), newline="") as f:
    for row in csv.DictReader(f):
        runs[row["run"]][int(row["trial"])] = float(row["final_success"])

if len(args) > 1:
    a, b = [], []
    for name, ref_name in zip(args[::2], args[1::2]):
        for n in (name, ref_name):
            if n not in runs:
                sys.exit(f"{n}: not in final_success.csv")
        trials = sorted(set(runs[ref_name]) & set(runs[name]))
        a += [runs[ref_name][k] for k in trials]
        b += [runs[name][k] for k in trials]
    p = "—" if a == b else f"{wilcoxon(a, b, correction=True, method='auto').pvalue:.2g}"
    mean = lambda xs: sum(xs) / len(xs)  # noqa: E731
    print(
        f"{' + '.join(args[::2])}: {len(a)} pairs, run {mean(b):.3f}, base {mean(a):.3f}, "
        f"base - run {mean(a) - mean(b):+.3f}, p = {p}"
    )
    sys.exit(0)

for name in sorted(runs):
    base, tag = name.split("__", 1)
    if base_tag is not None:
        ref_name = f"{base}__{base_tag}"
        if ref_name not in runs:
            continue
    else:
        # Held-out runs (seeds 50-99, tags `ho_*`) pair with the `ho_fz` run of those seeds.
        ref_name = f"{base}__ho_fz" if tag.startswith("ho_") else f"{base}__ref"
    if name == ref_name or (base_tag is None and tag == "ref"):
        continue
    ref = runs.get(ref_name)
    if ref is None:
        print(f"{name}: no base run {ref_name} in the file")
        continue
    trials = sorted(set(ref) & set(runs[name]))
    if not trials:
        print(f"{name}: no seed in common with {ref_name}")
        continue
    a = [ref[k] for k in trials]
    b = [runs[name][k] for k in trials]
    mean = sum(x - y for x, y in zip(a, b)) / len(trials)
    if all(x == y for x, y in zip(a, b)):
        print(f"{name}: {len(trials)} pairs with {ref_name}, identical")
        continue
    p = wilcoxon(a, b, correction=True, method="auto").pvalue
    print(f"{name}: {len(trials)} pairs, mean {ref_name} - run {mean:+.3f}, p = {p:.2g}")
