"""Pictures of a certificate as matplotlib figures (``pip install roaguard[plot]``).

The slice figure shows, in a plane of two states through trim (the other states at trim),
the certified set ``{V <= gamma}``, the certified ellipsoid ``{x'Nx <= beta}``, an optional
Monte Carlo bound ellipse, and sample upsets coloured by whether they return to trim.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Optional, Sequence, Tuple

import numpy as np

from ._errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    from . import Certificate, Model


def _plane(cert: "Certificate", plane: Optional[Sequence[str]]) -> Tuple[int, int]:
    names = cert.states
    if plane is None:
        if "alpha" in names and "q" in names:
            return names.index("alpha"), names.index("q")
        if "beta" in names and "alpha" in names:
            return names.index("beta"), names.index("alpha")
        return 0, min(1, len(names) - 1)
    if len(plane) != 2 or plane[0] == plane[1]:
        raise InputError("plane needs two different state names, e.g. ('alpha', 'q')")
    missing = [p for p in plane if p not in names]
    if missing:
        raise InputError(f"plane: the certificate has no state {missing[0]!r} (states: {', '.join(names)})")
    return names.index(plane[0]), names.index(plane[1])


def _ellipse(shape: np.ndarray, level: float, i: int, j: int, k: int = 400) -> np.ndarray:
    """The slice of ``{x'Nx = level}`` in the plane (i, j) through the centre."""
    theta = np.linspace(0.0, 2.0 * np.pi, k)
    u = np.zeros((k, shape.shape[0]))
    u[:, i] = np.cos(theta)
    u[:, j] = np.sin(theta)
    q = np.einsum("ka,ab,kb->k", u, shape, u)
    r = np.sqrt(level / q)
    return np.column_stack([r * u[:, i], r * u[:, j]])


def plot_slice(
    cert: "Certificate",
    model: "Model",
    *,
    plane: Optional[Sequence[str]] = None,
    beta_upper: Optional[float] = None,
    trajectories: int = 12,
    t_end: float = 20.0,
    ax: Any = None,
    grid: int = 241,
) -> Any:
    """The certified set in a plane through trim; returns the figure.

    ``beta_upper`` (a :func:`roaguard.bound` result's ``beta_mc``) draws the Monte Carlo
    bound; ``trajectories`` upsets start on a ring just outside the certified ellipsoid and
    are coloured by whether they return to trim (in the polynomial model).
    """
    import matplotlib.pyplot as plt

    i, j = _plane(cert, plane)
    n = len(cert.states)
    shape = cert.shape
    outer = beta_upper if beta_upper is not None else cert.beta
    ext = _ellipse(shape, max(outer, cert.beta) * 4.0, i, j)
    hi = np.abs(ext).max(axis=0)
    xs = np.linspace(-hi[0], hi[0], grid)
    ys = np.linspace(-hi[1], hi[1], grid)
    gx, gy = np.meshgrid(xs, ys)
    pts = np.tile(cert.trim, (gx.size, 1))
    pts[:, i] += gx.ravel()
    pts[:, j] += gy.ravel()
    v = cert.evaluate_v(pts).reshape(gx.shape)
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.4, 6.4), layout="constrained")
    else:
        fig = ax.figure
    t0 = cert.trim
    ax.contourf(gx + t0[i], gy + t0[j], v, levels=[-np.inf, cert.gamma], colors=["#cfe3f5"])
    ax.contour(gx + t0[i], gy + t0[j], v, levels=[cert.gamma], colors=["#1f5f99"], linewidths=1.2)
    e = _ellipse(shape, cert.beta, i, j)
    ax.plot(
        e[:, 0] + t0[i],
        e[:, 1] + t0[j],
        color="#0b7a3b",
        lw=1.6,
        label=f"certified x'Nx = beta ({cert.beta:.4g})",
    )
    if beta_upper is not None:
        b = _ellipse(shape, beta_upper, i, j)
        ax.plot(
            b[:, 0] + t0[i],
            b[:, 1] + t0[j],
            "--",
            color="#b03a2e",
            lw=1.2,
            label=f"Monte Carlo bound ({beta_upper:.4g})",
        )
    if trajectories > 0:
        ring = _ellipse(shape, cert.beta * 1.15, i, j, k=trajectories + 1)[:-1]
        for r in ring:
            x0 = np.array(t0, dtype=float)
            x0[i] += r[0]
            x0[j] += r[1]
            t, x = model.simulate(x0, t_end)
            back = np.allclose(x[-1], t0, atol=1e-3 * (1 + np.abs(t0).max()))
            ax.plot(x[:, i], x[:, j], color="#555555" if back else "#d35400", lw=0.7, alpha=0.8)
        ax.plot([], [], color="#555555", lw=0.7, label="upsets that return to trim")
        ax.plot([], [], color="#d35400", lw=0.7, label="upsets that do not")
    ax.plot([], [], color="#1f5f99", lw=1.2, label="V = gamma")
    ax.plot([t0[i]], [t0[j]], "k+", ms=9)
    ax.set_xlim(xs[0] + t0[i], xs[-1] + t0[i])
    ax.set_ylim(ys[0] + t0[j], ys[-1] + t0[j])
    u = cert.units
    ax.set_xlabel(f"{cert.states[i]} [{u[i]}]")
    ax.set_ylabel(f"{cert.states[j]} [{u[j]}]")
    ax.set_title(
        f"{cert.model_name}: certified region (degree {cert.degree}), slice through trim"
        if n > 2
        else f"{cert.model_name}: certified region (degree {cert.degree})"
    )
    if cert.units[i] == cert.units[j]:
        ax.set_aspect("equal")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2, fontsize=8, frameon=False)
    return fig


def plot_history(cert: "Certificate", *, ax: Any = None) -> Any:
    """The best certified beta after each V-s iteration, by degree; returns the figure."""
    import matplotlib.pyplot as plt

    hist = cert.history
    if not hist:
        raise InputError("the certificate has no history (it was loaded from a file, not certified here)")
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
    else:
        fig = ax.figure
    for d in sorted({h["degree"] for h in hist}):
        pts = [(k, h["best_beta"]) for k, h in enumerate(hist) if h["degree"] == d]
        ax.plot([p[0] for p in pts], [p[1] for p in pts], ".-", label=f"degree {d}")
    ax.set_xlabel("iteration (all degrees)")
    ax.set_ylabel("best certified beta")
    ax.set_title(f"{cert.model_name}: convergence")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig
