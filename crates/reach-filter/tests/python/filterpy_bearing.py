"""filterpy's range-bearing UKF (make_ukf of examples/bearing_filterpy.py) on measurements read
from stdin, one "range bearing" line per step; prints, per step, x (4 values), P (16,
row-major) and the NIS on one line. The argument picks the points: `merwe` (alpha 1, beta 2,
kappa 0, the example's) or `julier` (kappa 1). Run by tests/filterpy.rs, which feeds the same
measurements to reach-filter and compares. Needs filterpy (`pip install filterpy`)."""
import pathlib
import sys

import numpy as np
from filterpy.kalman import JulierSigmaPoints

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "examples"))
from bearing_filterpy import make_ukf  # noqa: E402

ukf = make_ukf(JulierSigmaPoints(4, kappa=1.0) if sys.argv[1:] == ["julier"] else None)
for line in sys.stdin:
    if not line.strip():
        continue
    z = np.array([float(v) for v in line.split()])
    ukf.predict()
    ukf.update(z)
    nis = ukf.y @ ukf.SI @ ukf.y
    print(" ".join(repr(float(v)) for v in [*ukf.x, *ukf.P.ravel(), nis]))
