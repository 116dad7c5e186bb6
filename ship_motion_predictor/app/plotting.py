"""Figures (matplotlib, Agg backend): the paper's Fig. 2 (kernel) and Fig. 4 (prediction)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..files import replacing


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path) -> None:
    """The figure to ``path`` (format from its extension), written through a temporary file."""
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    with replacing(path) as tmp:
        fig.savefig(tmp, dpi=110, format=fmt)


def plot_kernel(t, values, horizon_s, path=None, title="", ax=None):
    """K(t) with the parts dropped by Eq. (35) (t < 0) and Eq. (38) ([0, T)) shaded."""
    plt = _pyplot()
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(8, 3.5))
    t = np.asarray(t)
    values = np.asarray(values)
    ax.plot(t, values * 1e3, color="k", lw=1.2, label="K(t)")
    ax.axvspan(t.min(), 0, color="tab:red", alpha=0.12, label="t < 0 (Eq. 35)")
    if horizon_s > 0:
        ax.axvspan(0, horizon_s, color="tab:orange", alpha=0.15,
                   label=f"[0, {horizon_s:g} s) (Eq. 38)")
    ax.axhline(0, color="0.6", lw=0.6)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("K (mrad / m / s)")
    ax.set_title(title or "Kaplan pitch kernel")
    ax.legend(loc="upper right", fontsize=8)
    if fig is not None:
        fig.tight_layout()
        _save(fig, path)
        plt.close(fig)


def plot_evaluation(result, path, window_s=120.0):
    """Predicted against measured pitch (Fig. 4), error vs horizon, and the kernel (Fig. 2)."""
    plt = _pyplot()
    series = result["series"]
    fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(9, 9.5))
    t = np.asarray(series["t_s"])
    sel = t <= t[0] + window_s
    a1.plot(t[sel], np.degrees(np.asarray(series["measured_rad"]))[sel], "k--", lw=1.0,
            label="measured pitch")
    a1.plot(t[sel], np.degrees(np.asarray(series["predicted_rad"]))[sel], "tab:blue", lw=1.2,
            label=f"predicted {series['horizon_s']:g} s ahead ({result['method']})")
    if "std_rad" in series:
        p = np.degrees(np.asarray(series["predicted_rad"]))[sel]
        s = np.degrees(np.asarray(series["std_rad"]))[sel]
        a1.fill_between(t[sel], p - s, p + s, color="tab:blue", alpha=0.15, label="±1σ")
    a1.set_xlabel("time the prediction is for (s)")
    a1.set_ylabel("pitch (deg, bow-down +)")
    a1.legend(fontsize=8, loc="upper right")
    a2.plot(result["horizons_s"], result["relative_rms_error"], "o-", color="tab:blue",
            label=result["method"])
    a2.axhspan(0.36, 0.49, color="0.85", label="Kaplan 1969, just under 6 s")
    a2.set_xlabel("horizon T (s)")
    a2.set_ylabel("σ_ε / σ_θ")
    a2.set_ylim(bottom=0)
    a2.grid(alpha=0.3)
    a2.legend(fontsize=8)
    plot_kernel(series["kernel_t_s"], series["kernel_rad_per_m_s"], series["horizon_s"],
                title="pitch kernel K(t) (Eq. 34)", ax=a3)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
