"""The paper's figure 4: eq. 35 under a random bounded disturbance, run in Rust by
omr.simulate, drawn with matplotlib (path, pose against the reference, tracking errors,
the wrench, ||W|| and ||s||), one PNG per panel group.

    python examples/paper_fig4.py [--controller rbf] [--seed 1] [--duration 100] [--out fig4]

Without a display matplotlib's Agg backend is used (MPLBACKEND=Agg forces it)."""

import argparse
import os
import time

import matplotlib

if not os.environ.get("DISPLAY") and "MPLBACKEND" not in os.environ:
    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import omr  # noqa: E402


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--controller", default="rbf", help="rbf, rbf-paper, pd or ct (default rbf)")
    p.add_argument("--seed", type=int, default=1, help="disturbance seed (default 1, the scenario's)")
    p.add_argument("--duration", type=float, default=None, help="seconds (default: the scenario's 100 s)")
    p.add_argument("--out", default="fig4", help="directory for the PNGs (default fig4)")
    a = p.parse_args(argv)

    start = time.perf_counter()
    run = omr.simulate("paper-fig4", controller=a.controller, seed=a.seed, duration=a.duration)
    wall = time.perf_counter() - start
    m = run.metrics
    print(f"paper-fig4 with {run.controller}, seed {run.seed}: {run.duration:.1f} s simulated in {wall:.2f} s")
    print(f"position RMS after the transient: {1000 * m['position_rms_after']:.3f} mm, "
          f"max {1000 * m['position_max_after']:.3f} mm; ultimate ||s|| {m['ultimate_s']:.5f}")

    os.makedirs(a.out, exist_ok=True)
    t, q, q_d, tau = run.t, run.q, run.q_d, run.tau
    e = q_d - q

    fig, ax = plt.subplots(2, 2, figsize=(11, 8))
    ax[0, 0].plot(q_d[:, 0], q_d[:, 1], "k--", label="desired")
    ax[0, 0].plot(q[:, 0], q[:, 1], label="actual")
    ax[0, 0].set(xlabel="x [m]", ylabel="y [m]", title="path")
    ax[0, 0].axis("equal")
    ax[0, 0].legend()
    for i, name in enumerate(("x [m]", "y [m]", "phi [rad]")):
        ax[0, 1].plot(t, q[:, i], label=name)
        ax[0, 1].plot(t, q_d[:, i], "k--", lw=0.8)
    ax[0, 1].set(xlabel="t [s]", title="pose (dashed: desired)")
    ax[0, 1].legend()
    for i, name in enumerate(("e_x [m]", "e_y [m]", "e_phi [rad]")):
        ax[1, 0].plot(t, e[:, i], label=name)
    ax[1, 0].set(xlabel="t [s]", title="tracking error")
    ax[1, 0].legend()
    for i, name in enumerate(("Fx [N]", "Fy [N]", "Mz [N m]")):
        ax[1, 1].plot(t, tau[:, i], label=name, lw=0.8)
    ax[1, 1].set(xlabel="t [s]", title="commanded wrench")
    ax[1, 1].legend()
    fig.suptitle(f"Fig. 4: eq. 35 under a random bounded disturbance ({run.controller})")
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "fig4_tracking.png"), dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax[0].plot(t, run.w_norm)
    ax[0].set(ylabel="||W||_F", title="network weights")
    ax[1].semilogy(t, np.maximum(run.s_norm, 1e-12))
    ax[1].set(xlabel="t [s]", ylabel="||s||", title="filtered error")
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "fig4_adaptation.png"), dpi=100)
    plt.close(fig)
    print(f"wrote {a.out}/fig4_tracking.png and {a.out}/fig4_adaptation.png")
    return run


if __name__ == "__main__":
    main()
