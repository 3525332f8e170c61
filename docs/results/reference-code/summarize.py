#!/usr/bin/env python3
"""Turn the stdout log and the instrumentation JSONL of one or two reference
runs into the compact CSV/TXT evidence of experiment h4, and compare two runs.

    python summarize.py OUTDIR NAME_A LOG_A JSONL_A NAME_B LOG_B JSONL_B
"""
import csv
import json
import os
import re
import sys

EPI = re.compile(r"^learning epi: (\d+)\s+epsilon: (\S+)\s+reward: (\S+)\s+success: (\S+)\s+"
                 r"steps: (\d+)\s+#states: (\d+)\s+#actions: (\d+)")
EVAL_AT = re.compile(r"^Evaluating policy at episode: (\d+)")
EVAL_SUCC = re.compile(r"^Evaluation mean success: \[(.*)\]")
EVAL_REW = re.compile(r"^Evaluation mean reward: \[(.*)\]")
SEL = re.compile(r"^Selected unstable states: (.*)$")
FRK = re.compile(r"^fraction: (\S+), k: (\d+)")
PAIR = re.compile(r"_(\d+), (\d+_\(\([^)]*\),\))\)")


def last_num(s):
    nums = re.findall(r"[-+]?\d*\.?\d+(?:[eE][-+]?\d+)?", s)
    return nums[-1] if nums else ""


def parse_log(path):
    episodes, evals, sels = [], [], []
    cur_eval, cur_rew, last_k = None, None, None
    with open(path, errors="replace") as fh:
        for line in fh:
            m = EPI.match(line)
            if m:
                e, eps, r, s, st, ns, na = m.groups()
                episodes.append([int(e), r, 1 if s == "True" else 0, int(st), int(ns), int(na)])
                continue
            m = EVAL_AT.match(line)
            if m:
                cur_eval = int(m.group(1))
                continue
            m = EVAL_REW.match(line)
            if m:
                cur_rew = last_num(m.group(1))
                continue
            m = EVAL_SUCC.match(line)
            if m and cur_eval is not None:
                evals.append([cur_eval, last_num(m.group(1)), cur_rew])
                continue
            m = FRK.match(line)
            if m:
                last_k = int(m.group(2))
                continue
            m = SEL.match(line)
            if m:
                pairs = ["%s|%s" % p for p in PAIR.findall(m.group(1))]
                sels.append((cur_eval, last_k, pairs, m.group(1)))
    return episodes, evals, sels


def crit_beta(top, k):
    """Largest beta on a 0.01 grid (1.00 .. 0.00) at which re-weighting only the
    logged top-12 entries with beta*td + (1-beta)*v changes the set of the
    first k from the set at beta = 1 (k held fixed).  '' = never."""
    ent = [(t["pair"], t["td"] or 0.0, t["v"] or 0.0) for t in top]
    def sel(b):
        h = sorted(ent, key=lambda e: b * e[1] + (1 - b) * e[2], reverse=True)
        return {e[0] for e in h[:k]}
    base = sel(1.0)
    for i in range(100, -1, -1):
        if sel(i / 100) != base:
            return i / 100
    return ""


def write_run(outdir, name, log, jsonl):
    episodes, evals, sels = parse_log(log)
    with open(os.path.join(outdir, f"{name}_episodes.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["episode", "return", "success", "steps", "n_states", "n_actions"])
        w.writerows(episodes)
    with open(os.path.join(outdir, f"{name}_evaluations.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["episode", "success_rate", "mean_return"])
        w.writerows(evals)
    with open(os.path.join(outdir, f"{name}_selections.txt"), "w") as fh:
        fh.write("# refinement episode k : selected (abstract-state id | abstract action), as printed by the reference\n")
        for i, (ep, k, pairs, _) in enumerate(sels):
            fh.write(f"{i + 1} {ep} k={k} : {' '.join(pairs)}\n")
    recs = [json.loads(l) for l in open(jsonl)] if os.path.exists(jsonl) else []
    with open(os.path.join(outdir, f"{name}_instrumentation.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["refinement", "episode", "beta", "fraction", "n_entries", "n_v_only_entries",
                    "count", "k", "kth_H", "k_plus_1_H", "gap_k_k1", "max_beta_td",
                    "max_one_minus_beta_v", "min_one_minus_beta_v_top12", "max_abs_v_raw",
                    "max_abs_one_minus_beta_v", "median_td_raw", "replica_matches",
                    "sel_equals_beta1", "sel_equals_annealed", "annealed_beta", "crit_beta_top12"])
        for r in recs:
            top = r["top"]
            vterms = [t["one_minus_beta_v"] for t in top if t["one_minus_beta_v"] is not None]
            gap = (r["kth_H"] - r["k_plus_1_H"]) if (r["kth_H"] is not None and r["k_plus_1_H"] is not None) else ""
            mav = r["max_abs_v_raw"]
            w.writerow([r["refinement"], 100 * r["refinement"], round(r["beta"], 6), round(r["fraction"], 6),
                        r["n_entries"], r["n_v_only_entries"], r["count"], r["k"],
                        r["kth_H"], r["k_plus_1_H"], gap, r["max_beta_td"], r["max_one_minus_beta_v"],
                        min(vterms) if vterms else "", mav,
                        (1 - r["beta"]) * mav if mav is not None else "", r["median_td_raw"],
                        r["replica_matches"], r["cf_beta1"]["selected"] == r["selected"],
                        r["cf_annealed"]["selected"] == r["selected"], round(r["cf_annealed"]["beta"], 6),
                        crit_beta(top, r["k"])])
    return episodes, evals, sels, recs


def main():
    outdir = sys.argv[1]
    a = (sys.argv[2],) + write_run(outdir, *sys.argv[2:5])
    b = (sys.argv[5],) + write_run(outdir, *sys.argv[5:8])
    lines = []
    na, nb = a[0], b[0]
    ea, eb = a[1], b[1]
    n = min(len(ea), len(eb))
    first = next((i for i in range(n) if ea[i] != eb[i]), None)
    lines.append(f"episodes parsed: {na}={len(ea)} {nb}={len(eb)}; compared {n}")
    lines.append("per-episode (return, success, steps, #states, #actions): " +
                 ("identical for all compared episodes" if first is None else
                  f"first difference at episode {ea[first][0]}: {na}={ea[first][1:]} {nb}={eb[first][1:]}"))
    sa, sb = a[3], b[3]
    m = min(len(sa), len(sb))
    firsts = next((i for i in range(m) if sa[i][3] != sb[i][3]), None)
    lines.append(f"refinements parsed: {na}={len(sa)} {nb}={len(sb)}; compared {m}")
    lines.append("Selected-unstable-states lines: " +
                 ("identical (byte for byte) at every compared refinement" if firsts is None else
                  f"first difference at refinement {firsts + 1} (episode {sa[firsts][0]})"))
    va, vb = a[2], b[2]
    k = min(len(va), len(vb))
    firstv = next((i for i in range(k) if va[i] != vb[i]), None)
    lines.append(f"evaluations compared: {k}; " + ("identical" if firstv is None else f"first difference at {va[firstv][0]}"))
    for name, recs in ((na, a[4]), (nb, b[4])):
        if recs:
            lines.append(f"{name}: replica matches original selection at {sum(r['replica_matches'] for r in recs)}/{len(recs)} refinements; "
                         f"selection == beta=1 counterfactual at {sum(r['cf_beta1']['selected'] == r['selected'] for r in recs)}/{len(recs)}; "
                         f"selection == annealed-beta counterfactual at {sum(r['cf_annealed']['selected'] == r['selected'] for r in recs)}/{len(recs)}")
    with open(os.path.join(outdir, "comparison.txt"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
