"""The figures of ``fomc simulate``, mirroring the paper's: states with the UPO dashed, u and S,
k_hat, the tracking errors e1, e2 of every controller, and (not in the paper) both errors on a log
scale, which is where convergence and steady state can be read (the errors named as in
:mod:`fomc.metrics`: the tracking error behind ``convergence_time``, the periodicity error behind
``periodicity_time``). A figure (or panel) is drawn only
when some controller has data for it: no k_hat figure without an adaptive controller, no S panel
without a sliding variable, no tracking errors without a target UPO."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fomc.io.json_output import write_atomic  # noqa: E402

COLOURS = {"adaptive": "black", "linear": "tab:red", "pyragas": "tab:green", "none": "tab:gray"}


def plot_simulation(result, out_dir: Path) -> list[Path]:
    frame = result.frame
    r = result.resolved
    plant_n = len(r["initial_state"])
    t_on = r["t_on"]
    title = f"{r['system']} ({r['scenario']}), alpha = {r['alpha']:g}, T = {r['period']:.4g} s"
    paths = []

    def finish(fig, axes, name):
        for ax in np.atleast_1d(axes):
            ax.axvline(t_on, color="tab:blue", lw=0.6, ls=":")
            ax.grid(alpha=0.3)
        np.atleast_1d(axes)[-1].set_xlabel("t [s]")
        fig.suptitle(title, fontsize=10)
        fig.tight_layout()
        path = write_atomic(out_dir / name,
                            lambda temporary: fig.savefig(temporary, dpi=110, format="png"))
        plt.close(fig)
        paths.append(path)

    groups = list(frame.groupby("controller", sort=False))
    fig, axes = plt.subplots(plant_n, 1, figsize=(9, 2.6 * plant_n), sharex=True)
    for i, ax in enumerate(np.atleast_1d(axes)):
        for name, part in groups:
            ax.plot(part["t"], part[f"x{i + 1}"], lw=0.8, color=COLOURS.get(name), label=name)
        if f"x{i + 1}_upo" in frame:
            part = groups[0][1]
            ax.plot(part["t"], part[f"x{i + 1}_upo"], "--", lw=0.9, color="tab:blue", label="UPO")
        ax.set_ylabel(f"x{i + 1}")
    np.atleast_1d(axes)[0].legend(loc="upper right", fontsize=8, ncol=4)
    finish(fig, axes, "states.png")

    with_surface = [(name, part) for name, part in groups if np.isfinite(part["S"]).any()]
    fig, axes = plt.subplots(
        2 if with_surface else 1, 1, figsize=(9, 5.2 if with_surface else 2.9), sharex=True
    )
    axes = np.atleast_1d(axes)
    for name, part in groups:
        axes[0].plot(part["t"], part["u"], lw=0.7, color=COLOURS.get(name), label=name)
    for name, part in with_surface:
        axes[1].plot(part["t"], part["S"], lw=0.7, color=COLOURS.get(name), label=name)
    axes[0].set_ylabel("u")
    if with_surface:
        axes[1].set_ylabel("S")
    axes[0].legend(loc="upper right", fontsize=8, ncol=4)
    finish(fig, axes, "control_and_surface.png")  # the S panel only where there is an S

    adaptive = [(name, part) for name, part in groups if np.isfinite(part["k_hat"]).any()]
    if adaptive:
        fig, ax = plt.subplots(1, 1, figsize=(9, 3))
        for name, part in adaptive:
            ax.plot(
                part["t"], part["k_hat"], lw=0.9, color=COLOURS.get(name), label=f"k_hat ({name})"
            )
        ax.axhline(r["disturbance_bound"], color="tab:blue", ls="--", lw=0.8, label="true bound k")
        ax.set_ylabel("k_hat")
        ax.legend(fontsize=8)
        finish(fig, ax, "k_hat.png")

    if "e1" in frame:
        fig, axes = plt.subplots(plant_n, 1, figsize=(9, 2.6 * plant_n), sharex=True)
        for i, ax in enumerate(np.atleast_1d(axes)):
            for name, part in groups:
                ax.plot(part["t"], part[f"e{i + 1}"], lw=0.8, color=COLOURS.get(name), label=name)
            ax.set_ylabel(f"e{i + 1} = x{i + 1} - x{i + 1}*")
        np.atleast_1d(axes)[0].legend(loc="upper right", fontsize=8, ncol=4)
        finish(fig, axes, "tracking_errors.png")

    fig, ax = plt.subplots(1, 1, figsize=(9, 3.4))
    for name, part in groups:
        if "tracking_error" in part:
            ax.semilogy(
                part["t"],
                part["tracking_error"],
                lw=0.8,
                color=COLOURS.get(name),
                label=f"{name}: tracking",
            )
        ax.semilogy(
            part["t"],
            part["delay_error"],
            lw=0.6,
            ls="--",
            color=COLOURS.get(name),
            label=f"{name}: periodicity",
        )
    ax.axhline(r["tolerance"], color="tab:blue", lw=0.6, ls=":")
    errors = "periodicity error ||x(t) - x(t - T)|| (dashed), the tolerance dotted"
    if "tracking_error" in frame:
        errors = f"tracking error ||x - x*|| (solid), {errors}"
    ax.set_title(errors, fontsize=8)
    ax.set_ylabel("error [state units]")
    ax.legend(fontsize=7, ncol=2)
    finish(fig, ax, "errors_log.png")
    return paths
