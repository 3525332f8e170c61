#!/usr/bin/env python3
"""Run the reference PEARL main.py with read-only instrumentation of the
state-selection step (pearl project, experiment h4).

Usage (from inside a copy of the reference checkout, so that os.getcwd() is
the reference root, as main.py expects):

    H4_LOG=/path/refinements.jsonl python instrument_ref.py --yaml ... --trial 1 ...

All arguments are passed unchanged to main.py.

What it does, without changing behaviour:
  * wraps Abstraction.find_k_unstable_states_actions: before calling the
    original, it recomputes (on its own data, never mutating the inputs or
    the agent) the TD part and V part of every heterogeneity entry exactly as
    the reference does, then calls the original and records what it
    returned.  One JSON line per refinement goes to $H4_LOG: beta, fraction,
    count, k, the k-th and (k+1)-th H value, the largest beta*TD and
    (1-beta)*V terms, the top entries, the original's selection, and the
    counterfactual selections for beta = 1 (TD only) and for the annealed
    beta schedule (1 - 0.02*i, floored as decay_beta does) on the SAME
    buffers.  It also checks that the replica's selection equals the
    original's.
  * if torch is not installed, it provides a no-op SummaryWriter for
    `torch.utils.tensorboard` (the reference only writes TensorBoard
    scalars with it; nothing is read back).
No random generator is touched; the replica only calls numpy mean/std.
"""
import json
import os
import runpy
import sys
import types

import numpy as np

sys.path.insert(0, os.getcwd())

try:  # tensorboard writer is output-only in the reference
    from torch.utils.tensorboard import SummaryWriter  # noqa: F401
except Exception:  # pragma: no cover
    class _NoopWriter:
        def __init__(self, *a, **k):
            pass

        def add_scalar(self, *a, **k):
            pass

        def close(self):
            pass

    torch = types.ModuleType("torch")
    tu = types.ModuleType("torch.utils")
    tb = types.ModuleType("torch.utils.tensorboard")
    tb.SummaryWriter = _NoopWriter
    torch.utils = tu
    tu.tensorboard = tb
    sys.modules["torch"] = torch
    sys.modules["torch.utils"] = tu
    sys.modules["torch.utils.tensorboard"] = tb

import src.abstraction.abstraction as A  # noqa: E402

LOG_PATH = os.environ.get("H4_LOG", "refinements.jsonl")
_orig = A.Abstraction.find_k_unstable_states_actions
_state = {"i": 0}


def _td_part(buffer):
    out = {}
    for state in buffer:
        a2v = {}
        for a in buffer[state]:
            if len(buffer[state][a]) > 0:
                mean = max(np.mean(buffer[state][a]), 1.0)
                v = np.std(buffer[state][a]) / mean
                if np.isnan(v):
                    v = 0
                a2v[a] = v
        if a2v:
            best = max(a2v, key=a2v.get)
            out[(state, best)] = a2v[best]
    return dict(sorted(out.items(), key=lambda it: it[1], reverse=True))


def _v_part(self, buffer, buffer_s):
    out = {}
    for s, acts in buffer.items():
        cs = list(self.abs_to_con.get(s, ()))
        if len(cs) <= 1 or len(acts) == 0:
            continue
        a2v = {}
        for a in acts:
            qm = [float(np.mean(np.atleast_1d(buffer_s[c][a]))) for c in cs
                  if c in buffer_s and a in buffer_s[c] and len(buffer_s[c][a]) > 0]
            if len(qm) > 1:
                arr = np.asarray(qm, dtype=float)
                with np.errstate(all="ignore"):
                    a2v[a] = float(np.std(arr) / np.mean(arr))
        if a2v:
            best = max(a2v, key=a2v.get)
            out[(s, best)] = a2v[best]
    return dict(sorted(out.items(), key=lambda it: it[1], reverse=True))


def _select(combined, beta, fraction, k_cap):
    h = {}
    for s in combined:
        for a in combined[s]:
            h[(s, a)] = beta * combined[s][a][0] + (1.0 - beta) * combined[s][a][1]
    h = dict(sorted(h.items(), key=lambda it: it[1], reverse=True))
    count = len([x for x in h.values() if round(x, 10) > 0.0])
    k = min(int(fraction * count), k_cap)
    sel = sorted(list(h.keys())[:k], key=lambda p: p[0].id)
    return h, count, k, sel


def _name(pair):
    return f"{pair[0].id}|{pair[1]!r}"


def _f(x):
    x = float(x)
    return None if not np.isfinite(x) else x


def patched(self, tderror_buffer, qvalue_buffer, qvalue_buffer_s_absa, fraction):
    i = _state["i"]
    _state["i"] += 1
    beta = float(self._beta)
    td = _td_part(tderror_buffer)
    v = _v_part(self, tderror_buffer, qvalue_buffer_s_absa)
    combined = {}
    for (s, a), x in td.items():
        combined.setdefault(s, {}).setdefault(a, [0.0, 0.0])[0] = x
    for (s, a), x in v.items():
        combined.setdefault(s, {}).setdefault(a, [0.0, 0.0])[1] = x
    h, count, k, sel = _select(combined, beta, fraction, self._k_cap)
    _, count1, k1, sel1 = _select(combined, 1.0, fraction, self._k_cap)
    # annealed schedule value at this refinement (TD-to-V preset)
    ba = 1.0
    for _ in range(i):
        if ba > 0.15:
            ba -= 0.02
    _, counta, ka, sela = _select(combined, ba, fraction, self._k_cap)

    result = _orig(self, tderror_buffer, qvalue_buffer, qvalue_buffer_s_absa, fraction)
    orig_sel = list(result[0])

    hv = list(h.values())
    entries = []
    for rank, (pair, val) in enumerate(h.items()):
        t, vv = combined[pair[0]][pair[1]]
        entries.append({"rank": rank + 1, "pair": _name(pair), "H": _f(val),
                        "td": _f(t), "v": _f(vv), "beta_td": _f(beta * t),
                        "one_minus_beta_v": _f((1.0 - beta) * vv)})
    td_terms = [beta * combined[p[0]][p[1]][0] for p in h]
    v_terms = [(1.0 - beta) * combined[p[0]][p[1]][1] for p in h]
    v_raw = [combined[p[0]][p[1]][1] for p in h if combined[p[0]][p[1]][1] != 0.0]
    td_raw = [combined[p[0]][p[1]][0] for p in h if combined[p[0]][p[1]][0] != 0.0]
    rec = {
        "refinement": i + 1, "beta": beta, "fraction": float(fraction),
        "n_entries": len(h), "n_td_entries": len(td), "n_v_entries": len(v),
        "n_v_only_entries": sum(1 for p in h if combined[p[0]][p[1]][0] == 0.0),
        "count": count, "k": k,
        "kth_H": _f(hv[k - 1]) if k >= 1 else None,
        "k_plus_1_H": _f(hv[k]) if len(hv) > k else None,
        "max_beta_td": _f(max(td_terms)) if td_terms else None,
        "max_one_minus_beta_v": _f(max(v_terms)) if v_terms else None,
        "max_abs_v_raw": _f(max(abs(x) for x in v_raw)) if v_raw else None,
        "median_abs_v_raw": _f(np.median(np.abs(v_raw))) if v_raw else None,
        "median_td_raw": _f(np.median(td_raw)) if td_raw else None,
        "selected": [_name(p) for p in orig_sel],
        "replica_matches": [_name(p) for p in sel] == [_name(p) for p in orig_sel],
        "cf_beta1": {"count": count1, "k": k1, "selected": [_name(p) for p in sel1]},
        "cf_annealed": {"beta": ba, "count": counta, "k": ka,
                        "selected": [_name(p) for p in sela]},
        "top": entries[:12],
    }
    with open(LOG_PATH, "a") as fh:
        fh.write(json.dumps(rec) + "\n")
    return result


A.Abstraction.find_k_unstable_states_actions = patched

sys.argv = ["main.py"] + sys.argv[1:]
runpy.run_path(os.path.join(os.getcwd(), "main.py"), run_name="__main__")
