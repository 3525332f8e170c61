#!/usr/bin/env python3
"""Greedy success of every method at the same training episode, from the committed run data.

The baselines' runs on Office, Pinball and Transport are shortened (HyAR: 200 episodes after its
warm-up), so their final success is not comparable with PEARL's at its full budget. Every run
evaluates on the same schedule (100 greedy episodes every `eval_every` = 100 training episodes),
so PEARL's evaluation at episode E *is* comparable. This prints, for each domain and each
episode E given, every method's greedy success at E over the trials all of them ran (mean ±
population std, per trial), and the paired Wilcoxon test of each method against
PEARL-flexible at E (scipy's `wilcoxon`, as `pearl report`; with 3 pairs the exact test cannot
go below p = 0.25).

    python3 docs/results/baselines/equal_budget.py [--episodes 100,200] [--data DIR]

DIR defaults to `docs/results/data/reference` beside this script. Output: a Markdown table on
standard output, and with `--csv FILE` the per-trial values as CSV. Nothing is written into the
source tree unless FILE points there.
"""

import argparse
import csv
import json
import os
import sys

sys.dont_write_bytecode = True

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_DATA = os.path.join(HERE, "..", "data", "reference")

# Run directory name -> method label; PEARL-flexible first (the reference of the tests).
METHODS = [
    ("flexible", "PEARL-flexible"),
    ("uniform", "PEARL-uniform"),
    ("mpdqn", "MP-DQN"),
    ("hyar_e200", "HyAR (200 episodes)"),
    ("hyar", "HyAR"),
]
DOMAINS = ["office", "pinball", "transport", "soccer"]


def trial_evals(run):
    """{trial index: {episode: success}} of a run directory (compact copy or full run)."""
    out = {}
    for name in sorted(os.listdir(run)):
        if not name.startswith("trial_"):
            continue
        path = os.path.join(run, name, "eval.csv")
        done = os.path.join(run, name, "done.json")
        if not (os.path.isfile(path) and os.path.isfile(done)):
            continue  # unfinished: never read
        with open(done) as f:
            k = int(json.load(f)["trial"])
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        out[k] = {int(r["episode"]): float(r["success_rate"]) for r in rows}
    return out


def mean_std(xs):
    m = sum(xs) / len(xs)
    return m, (sum((x - m) ** 2 for x in xs) / len(xs)) ** 0.5


def wilcoxon_p(a, b):
    try:
        from scipy.stats import wilcoxon
    except ImportError:
        return None
    d = [x - y for x, y in zip(a, b)]
    if all(x == 0 for x in d):
        return None
    return float(wilcoxon(d, correction=True, method="auto").pvalue)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", default="100,200", help="comma-separated training episodes")
    ap.add_argument("--data", default=DEFAULT_DATA, help="directory of <domain>_<method> runs")
    ap.add_argument("--csv", help="write the per-trial values here")
    args = ap.parse_args()
    try:
        episodes = [int(e) for e in args.episodes.split(",")]
    except ValueError:
        sys.exit(f"--episodes: {args.episodes!r} is not a comma-separated list of integers")
    if not os.path.isdir(args.data):
        sys.exit(f"--data: {args.data} is not a directory")

    rows = []
    print("| domain | episode | method | trials | greedy success | per trial | p against PEARL-flexible |")
    print("|---|---:|---|---:|---:|---|---:|")
    for domain in DOMAINS:
        runs = {}
        for suffix, label in METHODS:
            run = os.path.join(args.data, f"{domain}_{suffix}")
            if os.path.isdir(run):
                runs[label] = trial_evals(run)
        baselines = [m for m in runs if not m.startswith("PEARL")]
        if not baselines or "PEARL-flexible" not in runs:
            continue
        for e in episodes:
            have = {m: {k for k, ev in t.items() if e in ev} for m, t in runs.items()}
            # The trials every baseline evaluated at e (PEARL has all 50).
            common = sorted(set.intersection(*(have[m] for m in baselines)) & have["PEARL-flexible"])
            if not common:
                continue
            ref = [runs["PEARL-flexible"][k][e] for k in common]
            for m, t in runs.items():
                if not set(common) <= have[m]:
                    continue
                xs = [t[k][e] for k in common]
                mu, sd = mean_std(xs)
                p = None if m == "PEARL-flexible" else wilcoxon_p(xs, ref)
                p_cell = "" if m == "PEARL-flexible" else ("—" if p is None else f"{p:.2g}")
                per = ", ".join(f"{x:.2f}" for x in xs)
                print(f"| {domain} | {e} | {m} | {len(xs)} | {mu:.3f} ± {sd:.3f} | {per} | {p_cell} |")
                rows += [(domain, e, m, k, x) for k, x in zip(common, xs)]
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["domain", "episode", "method", "trial", "success_rate"])
            w.writerows(rows)


if __name__ == "__main__":
    main()
