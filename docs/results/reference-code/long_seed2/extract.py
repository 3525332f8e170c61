#!/usr/bin/env python3
"""Turn the stdout log of one reference run into episodes.csv and evaluations.csv
(using ../summarize.py's parser).

    python extract.py STDOUT_LOG OUTDIR
"""
import csv
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from summarize import parse_log  # noqa: E402

log, out = sys.argv[1], sys.argv[2]
episodes, evals, _ = parse_log(log)
with open(os.path.join(out, "episodes.csv"), "w", newline="") as fh:
    w = csv.writer(fh)
    w.writerow(["episode", "return", "success", "steps", "n_states", "n_actions"])
    w.writerows(episodes)
with open(os.path.join(out, "evaluations.csv"), "w", newline="") as fh:
    w = csv.writer(fh)
    w.writerow(["episode", "success_rate", "mean_return"])
    w.writerows(evals)
print(f"{len(episodes)} episodes, {len(evals)} evaluations")
