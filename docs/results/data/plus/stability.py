"""The tables of docs/results/PLUS.md, section "Stable greedy policies", from greedy_evals.csv
(beside this script): each run of PAIRS below against its base run, trials paired by seed.

Per run: the final greedy success (mean ± population std), the mean of each trial's best
evaluation, trials ending ≥ 0.9, falling trials (an evaluation more than 0.3 below the running
best after the trial first reached 0.9, as greedy.py counts them), the mean over all
evaluations. Tests, two-sided, over the paired seeds: the final success by the Wilcoxon
signed-rank test (scipy.stats.wilcoxon(base, run, correction=True, method="auto"), pearl
report's test; zero differences dropped); the falling trials and the trials ending ≥ 0.9 by
McNemar's exact test (a binomial test of the pairs where the two runs disagree); each trial's
mean over its evaluations (the area under its learning curve) by the Wilcoxon test. A pair whose
held-out counterpart (`ho_` runs, seeds 50-99) is in the file is also tested over all 100
seeds, the Office-flexible `x_gate5`, `ev`, `x_pool_esc_k3`, `x_pool_esc_leaf` and `tnt` runs
over the six seed sets of seeds 0-299, `x_pool_floor0.98` over seeds 0-149, `tnt` over seeds
300-449 and 0-449, and Office uniform's `tnt` over seeds 0-149 (the last lines). Needs scipy:

    python3 docs/results/data/plus/stability.py          # every pair below
    python3 docs/results/data/plus/stability.py RUN BASE # one pair
"""

import statistics
import sys

from scipy.stats import binomtest, wilcoxon

sys.dont_write_bytecode = True  # importing evals writes no __pycache__ here

from evals import falls, read_curves  # noqa: E402

# The six Office-flexible seed sets of seeds 0-299: 0-49, then `ho_` 50-99, `ho2_` 100-149,
# `ho3_` 150-199, `ho4_` 200-249 and `ho5_` 250-299.
SEED_SETS = ["", "ho_", "ho2_", "ho3_", "ho4_", "ho5_"]
# Three more for the time limit's confirmation (section "A time limit that bootstraps"): `ho6_`
# 300-349, `ho7_` 350-399, `ho8_` 400-449.
SEED_SETS_450 = SEED_SETS + ["ho6_", "ho7_", "ho8_"]

# (run, base): `esc` = the Office and Transport plus presets before this section (stuck
# escape), `ga<τ>` = plus.greedy_average = τ, `gate` = plus.refine_after_success, `ho_` = held-out
# seeds 50-99, `plus` = the Soccer plus presets, `ref` = Pinball's (its plus presets are its
# reference presets).
PAIRS = [
    *(
        ("office_flexible__esc_ga" + t, "office_flexible__esc")
        for t in ["0.005", "0.01", "0.02", "0.05", "0.1"]
    ),
    ("office_flexible__esc_gate", "office_flexible__esc"),
    ("office_flexible__esc_gate_ga0.02", "office_flexible__esc"),
    ("office_flexible__esc_gate_ga0.02", "office_flexible__esc_ga0.02"),
    ("office_flexible__esc_gate_ga0.02", "office_flexible__esc_gate"),
    ("office_uniform__esc_ga0.02", "office_uniform__esc"),
    ("office_uniform__esc_gate_ga0.02", "office_uniform__esc"),
    ("office_uniform__esc_gate_ga0.02", "office_uniform__esc_ga0.02"),
    ("office_flexible__ho_esc_ga0.02", "office_flexible__ho_esc"),
    ("office_flexible__ho_esc_gate_ga0.02", "office_flexible__ho_esc"),
    ("office_flexible__ho_esc_gate_ga0.02", "office_flexible__ho_esc_ga0.02"),
    ("office_uniform__ho_esc_ga0.02", "office_uniform__ho_esc"),
    ("office_uniform__ho_esc_gate_ga0.02", "office_uniform__ho_esc"),
    ("office_uniform__ho_esc_gate_ga0.02", "office_uniform__ho_esc_ga0.02"),
    ("transport_flexible__esc_ga0.02", "transport_flexible__esc"),
    ("transport_flexible__esc_gate_ga0.02", "transport_flexible__esc"),
    ("transport_flexible__ho_esc_ga0.02", "transport_flexible__ho_esc"),
    ("transport_uniform__esc_ga0.02", "transport_uniform__esc"),
    ("transport_uniform__esc_gate_ga0.02", "transport_uniform__esc"),
    ("soccer_flexible__plus_ga0.02", "soccer_flexible__plus"),
    ("soccer_uniform__plus_ga0.02", "soccer_uniform__plus"),
    ("gymgoal_flexible__plus_ga0.02", "gymgoal_flexible__plus"),
    ("gymgoal_uniform__plus_ga0.02", "gymgoal_uniform__plus"),
    ("pinball_flexible__ga0.02", "pinball_flexible__ref"),
    ("pinball_uniform__ga0.02", "pinball_uniform__ref"),
    # `x_*`: the scratch patches of patches/ (not switches of pearl; patches/README.md), each
    # against today's Office-flexible plus preset.
    *(
        ("office_flexible__x_" + t, "office_flexible__esc_gate_ga0.02")
        for t in ["shadow", "twoleaf", "esc_k2", "esc_k3", "esc_k5", "esc_k8", "esc_leaf",
                  "esc_second", "snap1", "snap3", "snap10"]
    ),
    ("office_flexible__ho_x_esc_k3", "office_flexible__ho_esc_gate_ga0.02"),
    # `guard50` = plus.guard_episodes = 50 on the plus preset before it (section "A guarded
    # greedy policy").
    ("office_flexible__guard50", "office_flexible__esc_gate_ga0.02"),
    ("office_uniform__guard50", "office_uniform__esc_gate_ga0.02"),
    ("transport_flexible__guard50", "transport_flexible__esc_ga0.02"),
    ("transport_uniform__guard50", "transport_uniform__esc"),
    ("office_flexible__ho_guard50", "office_flexible__ho_esc_gate_ga0.02"),
    ("office_uniform__ho_guard50", "office_uniform__ho_esc_gate_ga0.02"),
    ("transport_flexible__ho_guard50", "transport_flexible__ho_esc_ga0.02"),
    # `guard100` = plus.guard_episodes = 100, against 50 (binary dffcf15, --set).
    ("office_flexible__guard100", "office_flexible__guard50"),
    ("office_flexible__ho_guard100", "office_flexible__ho_guard50"),
    # `pool` = plus.guard_pool on top of the guard: today's Office and Transport plus presets
    # (binary bc9781d), against `guard50` (section "Pooling the incumbent's validation
    # episodes"); `ho2_` = seeds 100-149, both binaries dffcf15 (guard50) and bc9781d.
    *(
        (f"{s}__{h}pool", f"{s}__{h}guard50")
        for s, h in [
            ("office_flexible", ""), ("office_flexible", "ho_"), ("office_flexible", "ho2_"),
            ("office_uniform", ""), ("office_uniform", "ho_"), ("office_uniform", "ho2_"),
            ("transport_flexible", ""), ("transport_flexible", "ho_"),
            ("transport_flexible", "ho2_"),
            ("transport_uniform", ""), ("transport_uniform", "ho_"),
        ]
    ),
    # `x_gate<k>`: scratch patch patches/gate_k.diff (refinement waits for k successful
    # training episodes), against today's Office-flexible preset, three seed sets.
    *(
        (f"office_flexible__{h}x_gate{k}", f"office_flexible__{h}pool")
        for k in ["5", "20"]
        for h in ["", "ho_", "ho2_"]
    ),
    # `ev`: plus.explore_visits on today's Office-flexible preset, seeds 0-299.
    *((f"office_flexible__{h}ev", f"office_flexible__{h}pool") for h in SEED_SETS),
    # The confirmation of `x_gate5` on fresh seeds 150-299, the same two binaries.
    *((f"office_flexible__{h}x_gate5", f"office_flexible__{h}pool") for h in SEED_SETS[3:]),
    # `tnt`: compat.timeout_is_terminal = false on the presets of `pool` (binary bc9781d, --set;
    # today's Office-flexible preset), nine seed sets of Office flexible (the `ho6_`-`ho8_` pool
    # runs are the same binary's), three of Office uniform, two of each Transport variant.
    *((f"office_flexible__{h}tnt", f"office_flexible__{h}pool") for h in SEED_SETS_450),
    *((f"office_uniform__{h}tnt", f"office_uniform__{h}pool") for h in SEED_SETS[:3]),
    *(
        (f"transport_{v}__{h}tnt", f"transport_{v}__{h}pool")
        for v in ["flexible", "uniform"]
        for h in SEED_SETS[:2]
    ),
    ("pinball_flexible__tnt", "pinball_flexible__ref"),
    ("pinball_flexible__ho_tnt", "pinball_flexible__ho_ref"),
    ("pinball_uniform__tnt", "pinball_uniform__ref"),
    # `pool`: plus.guard_episodes = 50 with plus.guard_pool on Pinball's presets of the time
    # (its reference presets; binary of 17d5350, --set), seeds 0-99 (section "The guard on
    # Pinball"); `pinball_uniform__ho_ref` is that binary's reference preset on seeds 50-99.
    *(
        (f"pinball_{v}__{h}pool", f"pinball_{v}__{h}ref")
        for v in ["flexible", "uniform"]
        for h in SEED_SETS[:2]
    ),
    # `x_pool_*`: scratch patches on the presets of `pool` (patches/README.md): the stuck escape
    # of 3 random steps, or random steps until out of the stuck abstract state
    # (escape_modes.diff), seeds 0-299; ε kept at least 0.98^(training successes)
    # (epsilon_floor.diff), seeds 0-149.
    *(
        (f"office_flexible__{h}x_pool_{t}", f"office_flexible__{h}pool")
        for t in ["esc_k3", "esc_leaf"]
        for h in SEED_SETS
    ),
    *((f"office_flexible__{h}x_pool_floor0.98", f"office_flexible__{h}pool") for h in SEED_SETS[:3]),
]

curves = read_curves()


def summary(name):
    c = curves[name]
    final = {k: sorted(v)[-1][1] for k, v in c.items()}
    fall = {k: falls(v) for k, v in c.items()}
    xs = list(final.values())
    every = [s for v in c.values() for _, s in v]
    mean = {k: statistics.fmean(s for _, s in v) for k, v in c.items()}
    return final, fall, (
        f"final {statistics.fmean(xs):.3f} ± {statistics.pstdev(xs):.3f}, "
        f"best {statistics.fmean(max(s for _, s in v) for v in c.values()):.3f}, "
        f"end>=0.9 {sum(x >= 0.9 for x in xs)}, falling {sum(fall.values())}, "
        f"mean over evals {statistics.fmean(every):.3f}"
    ), mean


def mcnemar(a, b):
    """Exact two-sided McNemar p of paired booleans, "—" when no pair disagrees."""
    only_a = sum(x and not y for x, y in zip(a, b))
    only_b = sum(y and not x for x, y in zip(a, b))
    if only_a + only_b == 0:
        return "—"
    return f"{binomtest(only_b, only_a + only_b, 0.5).pvalue:.2g}"


def compare(run, base, label=None):
    if run not in curves or base not in curves:
        print(f"{run} vs {base}: not in greedy_evals.csv")
        return
    f1, d1, s1, m1 = summary(run)
    f0, d0, s0, m0 = summary(base)
    ks = sorted(set(f0) & set(f1))
    a, b = [f0[k] for k in ks], [f1[k] for k in ks]
    p = "—" if a == b else f"{wilcoxon(a, b, correction=True, method='auto').pvalue:.2g}"
    wa, wb = [m0[k] for k in ks], [m1[k] for k in ks]
    p_auc = "—" if wa == wb else f"{wilcoxon(wa, wb, correction=True, method='auto').pvalue:.2g}"
    print(f"{label or run + ' vs ' + base} ({len(ks)} seeds)")
    print(f"  run:  {s1}")
    print(f"  base: {s0}")
    print(
        f"  final run − base {statistics.fmean(y - x for x, y in zip(a, b)):+.3f} (Wilcoxon p {p}); "
        f"falling McNemar p {mcnemar([d0[k] for k in ks], [d1[k] for k in ks])}; "
        f"end>=0.9 McNemar p {mcnemar([x >= 0.9 for x in a], [y >= 0.9 for y in b])}; "
        f"mean over evals Wilcoxon p {p_auc}"
    )


def compare_sets(run, base, prefixes, label):
    """`run` against `base` over several seed sets (`<domain>__<prefix><tag>` runs) as one."""
    domain, rt = run.split("__", 1)
    bt = base.split("__", 1)[1]
    names = [(f"{domain}__{h}{rt}", f"{domain}__{h}{bt}") for h in prefixes]
    if not all(r in curves and b in curves for r, b in names):
        return
    pooled_r, pooled_b = f"{run}+sets", f"{base}+sets"
    curves[pooled_r], curves[pooled_b] = {}, {}
    for r, b in names:
        curves[pooled_r].update(curves[r])
        curves[pooled_b].update(curves[b])
    compare(pooled_r, pooled_b, f"{run} vs {base}, {label}")


if __name__ == "__main__":
    if len(sys.argv) == 3:
        compare(sys.argv[1], sys.argv[2])
    else:
        for run, base in PAIRS:
            compare(run, base)
        for run, base in PAIRS:
            if not run.split("__", 1)[1].startswith("ho_"):
                # Seeds 0-99: each run with its held-out run (seeds 50-99).
                compare_sets(run, base, ["", "ho_"], "seeds 0-99")
        for run in ["office_flexible__ev", "office_flexible__x_gate5"]:
            compare_sets(run, "office_flexible__pool", SEED_SETS, "seeds 0-299")
        for run in ["office_flexible__x_pool_esc_k3", "office_flexible__x_pool_esc_leaf",
                    "office_flexible__tnt"]:
            compare_sets(run, "office_flexible__pool", SEED_SETS, "seeds 0-299")
        compare_sets("office_flexible__x_pool_floor0.98", "office_flexible__pool", SEED_SETS[:3],
                     "seeds 0-149")
        compare_sets("office_flexible__tnt", "office_flexible__pool", SEED_SETS_450[6:],
                     "seeds 300-449")
        compare_sets("office_flexible__tnt", "office_flexible__pool", SEED_SETS_450,
                     "seeds 0-449")
        compare_sets("office_uniform__tnt", "office_uniform__pool", SEED_SETS[:3], "seeds 0-149")
