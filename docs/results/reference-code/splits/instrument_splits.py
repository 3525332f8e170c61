"""Run the reference PEARL main.py with read-only logging of every flexible split attempt
(pearl project): per call of Abstraction.find_flexible_refinement, the number of concrete
states with a value for the unstable action, the number of distinct values, whether the
values are constant (NaN after normalising), the clusters found and whether a classifier
resulted. One JSON line per call to $H5_LOG. Behaviour is unchanged: the wrappers only read
arguments and results. Run from the root of a copy of the reference checkout."""
import json, os, runpy, sys, types
import numpy as np
sys.path.insert(0, os.getcwd())
try:
    from torch.utils.tensorboard import SummaryWriter  # noqa: F401
except Exception:
    class _W:
        def __init__(self, *a, **k): pass
        def add_scalar(self, *a, **k): pass
        def close(self): pass
    torch = types.ModuleType("torch"); tu = types.ModuleType("torch.utils"); tb = types.ModuleType("torch.utils.tensorboard")
    tb.SummaryWriter = _W; torch.utils = tu; tu.tensorboard = tb
    sys.modules.update({"torch": torch, "torch.utils": tu, "torch.utils.tensorboard": tb})
import src.abstraction.abstraction as A
import src.abstraction.flexible_refinement as F
LOG = open(os.environ["H5_LOG"], "a")
_cur = {}
_init = F.FlexibleRefinement.__init__
def init(self, unstable_state, points, values, *a, **k):
    v = np.asarray(values, dtype=float)
    _cur.update(n=int(len(v)), distinct=int(len(np.unique(v[~np.isnan(v)]))) if len(v) else 0,
                nan=bool(np.isnan(v).any()))
    return _init(self, unstable_state, points, values, *a, **k)
F.FlexibleRefinement.__init__ = init
A.FlexibleRefinement = F.FlexibleRefinement
_fc = F.FlexibleRefinement.find_clusters
def fc(self):
    out = _fc(self)
    _cur.update(n_clusters=int(out[0]), clf=out[2] is not None)
    return out
F.FlexibleRefinement.find_clusters = fc
_ffr = A.Abstraction.find_flexible_refinement
def ffr(self, unstable_state, unstable_action, tb, qb):
    _cur.clear()
    out = _ffr(self, unstable_state, unstable_action, tb, qb)
    rec = dict(_cur); rec["abs_to_con"] = len(self.abs_to_con.get(unstable_state, ()))
    rec["split"] = out[0] is not None; rec["leaves"] = len(self._tree._leaves)
    LOG.write(json.dumps(rec) + "\n"); LOG.flush()
    return out
A.Abstraction.find_flexible_refinement = ffr
runpy.run_path(os.path.join(os.getcwd(), "main.py"), run_name="__main__")
