"""Figures of a run in the style of the seed's Figs. 5-6 (analysis side: matplotlib)."""

from __future__ import annotations

from pathlib import Path

from quadfmu.models.scenario import Scenario
from quadfmu.results import Result
from quadfmu.studies.metrics import reference


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_run(result: Result, path: str | Path, scenario: Scenario | None = None,
             title: str | None = None) -> Path:
    """Pitch reference vs response, parasitic roll and yaw, rotor speeds, robust term."""
    plt = _pyplot()
    scenario = scenario if scenario is not None else Scenario()
    names = set(result.names)
    t = result.array("time")
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    ax = axes[0, 0]
    ax.plot(t, reference(scenario, "theta", t), "k--", lw=1.2, label=r"$\theta_{ref}$")
    ax.plot(t, result.array("plant.theta"), lw=1.2, label=r"$\theta$")
    ax.set_ylabel("pitch (rad)")
    ax.set_title("Pitch tracking")
    ax.legend(loc="lower right")
    ax = axes[0, 1]
    for axis, label in (("phi", r"$\phi$"), ("psi", r"$\psi$")):
        ax.plot(t, 1e3 * result.array(f"plant.{axis}"), lw=1.0, label=label)
    ax.set_ylabel("parasitic angle (mrad)")
    ax.set_title("Parasitic roll and yaw")
    ax.legend(loc="upper right")
    ax = axes[1, 0]
    for i in range(1, 5):
        col = f"controller.Omega{i}"
        if col in names:
            ax.plot(t, result.array(col), lw=1.0, label=rf"$\Omega_{i}$")
    ax.set_ylabel("rotor speed (rad/s)")
    ax.set_xlabel("time (s)")
    ax.set_title("Propeller angular velocities")
    ax.legend(loc="upper right", ncol=2)
    ax = axes[1, 1]
    if "controller.u_theta" in names:
        for axis, label in (("phi", r"$u_\phi$"), ("theta", r"$u_\theta$"), ("psi", r"$u_\psi$")):
            ax.plot(t, result.array(f"controller.u_{axis}"), lw=1.0, label=label)
        ax.set_ylabel(r"robust term u (rad/s$^2$)")
        ax.legend(loc="upper right")
        if "controller.z_norm" in names:
            ax2 = ax.twinx()
            ax2.plot(t, result.array("controller.z_norm"), color="0.6", lw=0.8)
            ax2.axhline(scenario.controller.epsilon, color="0.6", ls=":", lw=0.8)
            ax2.set_ylabel(r"$\|z\|$ (grey), $\epsilon$ (dotted)")
    else:
        ax.text(0.5, 0.5, "the controller exposes no robust term", ha="center",
                transform=ax.transAxes)
    ax.set_xlabel("time (s)")
    ax.set_title("Robust term")
    for a in axes.flat:
        a.grid(True, alpha=0.3)
    fig.suptitle(title or "Robust inverse dynamics control, default scenario")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
