"""The Office-flexible trials of the `plus` preset before its time limit bootstrapped (runs
`__pool`, seeds 0-299; PLUS.md, "A time limit that bootstraps") that end below 0.9, each one
replayed: every trial of the runs below whose last evaluation in greedy_evals.csv is below 0.9
is trained again with that preset (today's with `compat.timeout_is_terminal = true`) and seed;
the replay's last evaluation must equal the committed one. Its policy.bin (the guard's incumbent, the policy the last evaluation played) is
then rolled out over 100 episodes with `--trace`; loops.py sorts how the failed episodes end,
and this script adds which items the agent holds when they end and in which order the
successful ones took them. Writes lows.csv beside this script (one row per trial) and prints it;
the runs and traces go to a temporary directory.

    PEARL=target/release/pearl python3 docs/results/data/plus/lows.py

Standard library only; about 5 s per trial.
"""

import csv
import os
import sys
import tempfile
from collections import defaultdict

sys.dont_write_bytecode = True  # importing evals, loops and replay writes no __pycache__ here

from evals import read_curves  # noqa: E402
from loops import endings  # noqa: E402
from replay import KINDS, is_replay, replay, write_table  # noqa: E402

# The Office-flexible plus preset of commit bc9781d on seeds 0-299, six runs of 50 trials.
RUNS = ["office_flexible__pool"] + [f"office_flexible__ho{k}_pool" for k in ("", "2", "3", "4", "5")]
ITEMS = ["none", "coffee", "mail", "both"]


def items(trace):
    """(failed episodes by the items held at their end, successful episodes that took the mail
    first, successful episodes that took the coffee first)."""
    by_ep = defaultdict(list)
    with open(trace, newline="") as f:
        for r in csv.DictReader(f):
            by_ep[int(r["episode"])].append(r)
    held = dict.fromkeys(ITEMS, 0)
    mail_first = coffee_first = 0
    for rows in by_ep.values():
        if any(r["success"] == "1" for r in rows):
            first = next(r for r in rows if r["coffee"] == "1" or r["mail"] == "1")
            if first["mail"] == "1" and first["coffee"] == "0":
                mail_first += 1
            else:
                coffee_first += 1
            continue
        last = rows[-1]
        held[ITEMS[int(last["coffee"] == "1") + 2 * int(last["mail"] == "1")]] += 1
    return held, mail_first, coffee_first


def main():
    pearl = os.environ.get("PEARL", "pearl")
    curves = read_curves()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for run in RUNS:
            for trial, c in sorted(curves[run].items()):
                episode, success = max(c)
                if success >= 0.9:
                    continue
                best = max(s for _, s in c)
                last, trace, rate = replay(pearl, tmp, "office", "flexible", "plus", trial,
                                           episode, ["compat.timeout_is_terminal=true"])
                replayed = is_replay(last, episode, success)
                n, ok, kinds = endings(trace)
                held, mail_first, coffee_first = items(trace)
                rows.append([run, trial, f"{success:g}", f"{best:g}", int(replayed), f"{rate:g}",
                             coffee_first, mail_first, n - ok]
                            + [kinds.get(k, 0) for k in KINDS] + [held[k] for k in ITEMS])
    header = (["run", "trial", "final_success", "best_success", "replayed", "rollout_success",
               "won_coffee_first", "won_mail_first", "rollout_failed"]
              + [k.replace(" ", "_") for k in KINDS] + [f"failed_holding_{k}" for k in ITEMS])
    write_table("lows.csv", header, rows)


if __name__ == "__main__":
    if sys.argv[1:]:
        sys.exit(__doc__)
    main()
