"""Which wheel parameters the sensors can determine (docs/ESTIMATION.md, "What can be
observed"): the rank of the Jacobian of what each sensor set fixes with respect to the 2N
parameters (each wheel's radius scale and drive-angle offset), by central differences in
numpy, independent of omni-core's calibration.

- wheels only: encoders alone determine the subspace the wheel speeds lie in, the range of
  `D` (its projector);
- wheels + gyro: that subspace together with the rotation the gyro measures;
- wheels + pose sensor: `D` itself (the reference gives the twist).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import omnidrive as od

# (layout, N, observable with: wheels only, wheels + gyro, wheels + pose sensor)
EXPECTED = [
    ("kiwi", 3, 0, 3, 6),
    ("symmetric4", 4, 3, 6, 8),
    ("mecanum", 4, 3, 6, 8),
    ("six", 6, 8, 11, 12),
]


def layout(name: str) -> od.Layout:
    return {
        "kiwi": lambda: od.Layout.regular(3, 0.09),
        "symmetric4": lambda: od.Layout.symmetric4(math.radians(30), 0.08),
        "mecanum": lambda: od.Layout.mecanum(0.12, 0.1),
        "six": lambda: od.Layout.regular(6, 0.09),
    }[name]()


def coupling(d: np.ndarray, positions: np.ndarray, params: np.ndarray) -> np.ndarray:
    """`D` of wheels with radius scales `s` and drive directions turned by `delta`: each row
    `(cos delta D_k + sin delta G_k) / s`, `G_k` the row of the direction turned by 90 degrees."""
    n = d.shape[0]
    s, delta = params[:n], params[n:]
    rows = []
    for k in range(n):
        e, p = d[k, :2], positions[k]
        g = np.array([-e[1], e[0], p[0] * e[0] + p[1] * e[1]])
        rows.append((math.cos(delta[k]) * d[k] + math.sin(delta[k]) * g) / s[k])
    return np.array(rows)


def projector(m: np.ndarray) -> np.ndarray:
    q, _ = np.linalg.qr(m)
    return (q @ q.T).ravel()


@pytest.mark.parametrize(("name", "n", "wheels", "gyro", "pose"), EXPECTED)
def test_observable_parameters(name: str, n: int, wheels: int, gyro: int, pose: int) -> None:
    lay = layout(name)
    d, positions = np.asarray(lay.D, float), np.asarray(lay.positions, float)
    assert d.shape == (n, 3)
    # The row form the derivative relies on: D_k = (e_k, p_k x e_k).
    for k in range(n):
        e, p = d[k, :2], positions[k]
        assert abs(d[k, 2] - (p[0] * e[1] - p[1] * e[0])) < 1e-9
    x0 = np.concatenate([np.ones(n), np.zeros(n)])
    sensors = {
        "wheels": projector,
        "gyro": lambda m: projector(np.vstack([m, [0.0, 0.0, 1.0]])),
        "pose": lambda m: m.ravel(),
    }
    ranks = {}
    for key, observe in sensors.items():
        h = 1e-6
        jac = np.array(
            [(observe(coupling(d, positions, x0 + dx)) - observe(coupling(d, positions, x0 - dx))) / (2 * h) for dx in np.eye(2 * n) * h]
        ).T
        sv = np.linalg.svd(jac, compute_uv=False)
        # Central differences are exact to about 1e-10 here; the singular values that count are
        # of order 0.01 to 1.
        ranks[key] = int((sv > 1e-5).sum())
    assert ranks == {"wheels": wheels, "gyro": gyro, "pose": pose}, ranks
