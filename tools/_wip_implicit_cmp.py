import sys, time; sys.path.insert(0,'/work/main')
import numpy as np
from cspine_ros.model.loader import load_model
from cspine_ros.model.state import neutral_state
from cspine_ros.model import integrate as I, kernels as K
mi = load_model('/tmp/ts/imp100.yaml', check_dt=False)
me = load_model('/tmp/ts/exp100.yaml', check_dt=False)
amp = 15
def exc(t):
    e = np.zeros(K.EXC_SIZE); g = 9.80665
    p = amp*g*np.sin(np.pi*(t-0.01)/0.1)**2 if 0.01 < t < 0.11 else 0.0
    e[0] = p*0.7; e[1] = p*0.7; e[2] = g
    return e
ts = np.linspace(0, 0.2, 41)
def run(m, dt):
    s = neutral_state(m); out=[s.y.copy()]
    for k in range(1, len(ts)):
        s = I.advance_to(m, s, ts[k], exc, dt=dt); out.append(s.y.copy())
    return np.array(out), int(s.failed.sum())
truth, nf = run(me, 5e-6); print("explicit 5 us failures", nf)
for scheme in ("w", "split"):
    I.IMPLICIT_SCHEME = scheme
    for dt in (25e-6, 50e-6, 62.5e-6, 100e-6):
        y, nf = run(mi, dt)
        if not np.all(np.isfinite(y)): print(scheme, dt, "diverged"); continue
        pe = np.max(np.abs(y[:, 0:3]-truth[:, 0:3]))*1e3
        allw = max(np.max(np.abs(y[:, o+10:o+13]-truth[:, o+10:o+13])) for o in range(0, mi.ny, 13))
        print(f"{scheme:6s} {dt*1e6:5.1f} us: failures {nf}, head pos err {pe:.5f} mm, max body w err {allw:.4g} rad/s")
