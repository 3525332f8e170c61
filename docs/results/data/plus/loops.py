"""How the failed episodes of a `pearl rollout --trace` CSV end.

    python3 loops.py TRACE.csv [TRACE.csv ...]

For every episode that never reports success, the last 100 steps are read: the number of
distinct leaves the agent is in, how often the leaf changes, how many steps were the stuck
escape's random actions, and the spread (max - min) of the first two state variables (the
position in Office and Transport, Pinball's x and y). An ending is
- "held at a wall" when at least 20 of the 100 steps are stuck escapes: the policy pushes the
  agent into a wall, each random step frees it and the next decision pushes it back,
- "cycle of k leaves" when the position spreads by less than 0.2 on both axes while the leaf
  changes at least 10 times: the agent circles among k adjacent abstract states (k = 2, 3-4, 5+),
- "pinned" when the position spreads by less than 0.05 on both axes otherwise,
- "other" otherwise (the agent wanders).
Prints one line per file: episodes, successes, and the failed episodes by kind; with
--total, one more line summing them.
Standard library only.
"""
import csv
import sys
from collections import Counter, defaultdict


def endings(path, tail=100):
    by_ep = defaultdict(list)
    with open(path, newline="") as f:
        rows = csv.DictReader(f)
        cols = rows.fieldnames
        x_col, y_col = cols[cols.index("reward") - 4], cols[cols.index("reward") - 3]
        for r in rows:
            by_ep[int(r["episode"])].append(r)
    kinds = Counter()
    successes = 0
    for ep, rows in sorted(by_ep.items()):
        if any(r["success"] == "1" for r in rows):
            successes += 1
            continue
        last = rows[-tail:]
        leaves = [r["leaf"] for r in last]
        changes = sum(a != b for a, b in zip(leaves, leaves[1:]))
        distinct = len(set(leaves))
        xs = [float(r[x_col]) for r in last]
        ys = [float(r[y_col]) for r in last]
        dx, dy = max(xs) - min(xs), max(ys) - min(ys)
        escapes = sum(r["escape"] == "1" for r in last)
        if escapes >= 20:
            kinds["held at a wall"] += 1
        elif dx < 0.2 and dy < 0.2 and changes >= 10:
            k = "2" if distinct <= 2 else "3-4" if distinct <= 4 else "5+"
            kinds[f"cycle of {k} leaves"] += 1
        elif dx < 0.05 and dy < 0.05:
            kinds["pinned"] += 1
        else:
            kinds["other"] += 1
    return len(by_ep), successes, kinds


def main():
    for path in sys.argv[1:]:
        n, ok, kinds = endings(path)
        parts = ", ".join(f"{k} {v}" for k, v in sorted(kinds.items()))
        print(f"{path}: {n} episodes, {ok} successes; failed: {parts or 'none'}")


if __name__ == "__main__":
    main()
