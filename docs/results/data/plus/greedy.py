"""The greedy-episode switches' table of docs/results/PLUS.md from greedy_evals.csv: per run,
the final greedy success (mean ± population std over trials), the mean of each trial's best
evaluation, how many trials end ≥ 0.9, how many "fall" (an evaluation more than 0.3 below the
running best after the trial first reached 0.9), the mean over all evaluations of all trials,
and the paired Wilcoxon signed-rank test of the final success against the run's reference
(`<domain>_<variant>__ref`), trials paired by seed: scipy.stats.wilcoxon(ref, run,
correction=True, method="auto"), pearl report's test (zero differences dropped). Needs scipy:

    python3 docs/results/data/plus/greedy.py
"""

import statistics
import sys

from scipy.stats import wilcoxon

sys.dont_write_bytecode = True  # importing evals writes no __pycache__ here

from evals import falls, read_curves  # noqa: E402

curves = read_curves()


def row(name):
    c = curves[name]
    final = {k: sorted(v)[-1][1] for k, v in c.items()}
    xs = list(final.values())
    every = [s for v in c.values() for _, s in v]
    return final, {
        "trials": len(xs),
        "final": f"{statistics.fmean(xs):.3f} ± {statistics.pstdev(xs):.3f}",
        "best": f"{statistics.fmean(max(s for _, s in v) for v in c.values()):.3f}",
        "end>=0.9": sum(x >= 0.9 for x in xs),
        "falling": sum(falls(v) for v in c.values()),
        "mean_over_evals": f"{statistics.fmean(every):.3f}",
    }


for name in sorted(curves):
    final, out = row(name)
    ref_name = name.split("__")[0] + "__ref"
    if name != ref_name and ref_name in curves:
        ref, _ = row(ref_name)
        ks = sorted(set(ref) & set(final))
        a, b = [ref[k] for k in ks], [final[k] for k in ks]
        if a == b:
            out["p"] = "identical"
        else:
            out["mean ref-run"] = f"{statistics.fmean(x - y for x, y in zip(a, b)):+.3f}"
            out["p"] = f"{wilcoxon(a, b, correction=True, method='auto').pvalue:.2g}"
    print(name, " ".join(f"{k}={v}" for k, v in out.items()))
