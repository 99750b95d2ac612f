"""roaguard from Python, start to finish: a model from SymPy (Van der Pol, reversed in
time) and a built-in one (the GTM short period), certified, bounded by Monte Carlo, proved
exactly, checked by the flight monitor, and drawn.

    pip install "./python[plot]"
    python python/examples/quickstart.py [OUT_DIR]     # pictures in OUT_DIR (default out/python)
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files, no window; drop this line in a notebook
import numpy as np
import sympy as sp

import roaguard

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/python")
out.mkdir(parents=True, exist_ok=True)

# 1. The reversed Van der Pol oscillator: its region of attraction is bounded by the
#    (unstable) limit cycle, so the Monte Carlo bound is close to the true region.
x1, x2 = sp.symbols("x1 x2")
vdp = roaguard.Model.from_sympy(
    [x1, x2], [-x2, x1 + (x1**2 - 1) * x2], name="vdp", box=[(-3, 3), (-3, 3)], shapes={"I": [1.0, 1.0]}
)
cert = roaguard.certify(vdp, degree=6)
mc = roaguard.bound(vdp, sims=4000)
proof = cert.verify()
print(
    f"Van der Pol: certified beta {cert.beta:.4f}, Monte Carlo bound {mc.beta_mc:.4f}, "
    f"exact proof {'passed' if proof.verified else 'FAILED'} in {proof.seconds:.2f} s"
)
print("  V =", sp.N(cert.V(), 4))
cert.save(out / "vdp.cert")
cert.plot(beta_upper=mc.beta_mc).savefig(out / "vdp-slice.png", dpi=120)
cert.plot_history().savefig(out / "vdp-history.png", dpi=120)

# 2. The GTM short period (NASA's Generic Transport Model), built in.
gtm = roaguard.Model.builtin("gtm-sp-cubic")
sp_cert = roaguard.certify(gtm, "N1", degree=4)
sp_mc = roaguard.bound(gtm, "N1", sims=4000)
print(
    f"GTM short period: beta {sp_cert.beta:.4f} (000: 1.76), Monte Carlo {sp_mc.beta_mc:.4f}, "
    f"proved: {sp_cert.verify().verified}"
)
sp_cert.plot(beta_upper=sp_mc.beta_mc).savefig(out / "gtm-sp-slice.png", dpi=120)

# 3. The flight monitor, loaded as flight software loads it (bound to the model, pinned to
#    the proved file), on a batch of upsets.
monitor = roaguard.Monitor(sp_cert, fingerprint=gtm.fingerprint, digest=sp_cert.digest)
rng = np.random.default_rng(0)
upsets = gtm.trim + rng.normal(scale=[0.15, 0.4], size=(1000, 2))
checks = monitor.check_many(upsets)
counts = {v.name: int((checks.verdict == v).sum()) for v in roaguard.Verdict}
print("monitor verdicts on 1000 upsets:", counts)
print(f"pictures in {out}/")
