import sys, time; sys.path.insert(0,'/work/main')
import numpy as np
from cspine_ros.model.loader import load_model
from cspine_ros.model.state import neutral_state
from cspine_ros.model import integrate as I, kernels as K
from cspine_ros.model import implicit_damping as D
mi = load_model('/tmp/ts/imp100.yaml', check_dt=False)
me = load_model('/work/main/config/full_cervical.yaml', check_dt=False)
exc = np.zeros(K.EXC_SIZE); exc[2] = 9.80665
N = 4000
for rep in range(3):
    for lab, m in (("explicit (shipped)", me), ("W-method", mi), ("split", mi)):
        s = neutral_state(m); ws = I.workspace(m); d = ws.data(s.failed)
        y = s.y.copy()
        best = 1e9
        for r in range(3):
            t0 = time.perf_counter()
            if lab.startswith("explicit"):
                K.rk4_advance(m.k, d, y, N, 5e-5, exc, exc)
            elif lab == "W-method":
                D.rk4_advance_w(m.k, m.k_stage, m.implicit_c, m.implicit_map, d, y, N, 5e-5, exc, exc, ws.implicit, ws.C0)
            else:
                D.rk4_advance_split(m.k, m.k_stage, m.implicit_c, m.implicit_map, d, y, N, 5e-5, exc, exc, ws.implicit)
            best = min(best, (time.perf_counter() - t0) / N * 1e6)
        print(f"{lab:20s} {best:6.2f} us/step")
