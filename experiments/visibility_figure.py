"""One tick of the visibility-aware rho, drawn: ``python -m experiments.visibility_figure [OUT.png]``.

The figure of docs/PLANNER.md, "Visibility-aware rho" (Sharma & How, "Look
Before You Leap", §IV, with the reveal credit of ``planner.critics.visibility_rho.reveal``). A
robot at 2 m/s closes in on a 0.5 m/s walker in its lane of a 3 m hallway;
the walker hides the passing lane beyond it. Two candidates of equal speed
that both end in the passing lane: the one that edges out at once (a peek,
then the pass) and the one that pulls out late (a blind pass). For each: the
hypothetical humans Psi (start dots; their paths drawn), coloured by the step
at which that candidate's own footprint first sees them (grey: never within
the horizon), ringed when they still cost loss; the candidate's path and its
footprint at the reveal check after 1 s.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from planner.critics.visibility_rho import footprint_of, occluders_of, unseen_psi, visibility_rho  # noqa: E402
from planner.footprint import blocked_by_walls  # noqa: E402
from planner.peek_pass import make_peek_planner  # noqa: E402
from planner.primitives import THETA, V  # noqa: E402
from planner.state import RobotState  # noqa: E402
from planner.synthetic import Walker, hallway_observation  # noqa: E402

DEFAULT_OUT = Path("docs/figures/visibility-rho-tick.png")


def _footprint_cells(ctx, cand: int, step: int) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    """Cell centres of the window seen from candidate ``cand`` at ``step`` (walls and walkers occluding)."""
    grid = ctx.local.grid
    xs, ys = grid.cell_centres()
    gx, gy = np.meshgrid(xs, ys)
    pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
    free = ~ctx.local.occupied.ravel()
    pts = pts[free]
    eye = np.repeat(ctx.states[cand, step, :2][None], pts.shape[0], axis=0)
    heading = np.full(pts.shape[0], ctx.states[cand, step, THETA])
    seen = footprint_of(ctx).covers(eye, heading, pts)
    seen &= ~blocked_by_walls(eye, pts, ctx.walls)
    occ = occluders_of(ctx)
    for centre, radius in zip(occ.centre_W[:, step - 1], occ.radius_m, strict=True):
        u = pts - eye
        length2 = np.maximum((u * u).sum(-1), 1e-9)
        rel = centre[None] - eye
        along = (rel * u).sum(-1)
        off2 = (rel * rel).sum(-1) - along**2 / length2
        seen &= ~((along > 0) & (along < length2) & (off2 < radius**2))
    return pts[seen, 0], pts[seen, 1]


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else DEFAULT_OUT
    obs = hallway_observation(
        RobotState(8.0, -0.75, 0.0, 2.0), (Walker(10.0, -0.75, 0.5),), goal_x_m=40.0, length_m=30.0
    )
    planner = make_peek_planner()
    ctx = planner.build_context(obs)
    risk = ctx.shared(visibility_rho)
    psi = ctx.shared(unseen_psi)
    end = ctx.states[:, -1]
    fast = (ctx.states[:, 10, V] >= 1.9) & (end[:, 1] > 0.1) & (end[:, 1] < 1.0)
    fast[np.setdiff1d(np.arange(ctx.size), ctx.free)] = False
    idx = np.flatnonzero(fast)
    # The peek: the fast candidate out in the passing lane soonest; the blind pass: the one out latest.
    out_step = np.array([int(np.argmax(ctx.states[k, :, 1] > -0.2)) for k in idx])
    peek, blind = int(idx[np.argmin(out_step)]), int(idx[np.argmax(out_step)])
    fig, axes = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    t_steps = ctx.params.horizon_steps
    for ax, cand, title in ((axes[0], peek, "peek, then pass"), (axes[1], blind, "blind pass")):
        ax.imshow(
            np.where(ctx.local.occupied, 2, np.where(ctx.local.visible, 0, 1)),
            origin="lower",
            extent=(ctx.local.grid.origin_x_m, ctx.local.grid.origin_x_m + ctx.local.grid.cols * 0.05,
                    ctx.local.grid.origin_y_m, ctx.local.grid.origin_y_m + ctx.local.grid.rows * 0.05),
            cmap=matplotlib.colors.ListedColormap(["white", "#d9d9d9", "#555555"]),
            vmin=0, vmax=2, aspect="equal",
        )
        fx, fy = _footprint_cells(ctx, cand, 10)
        ax.scatter(fx, fy, s=1, c="#9ecae1", alpha=0.35, linewidths=0, label="footprint at t = 1 s")
        mine = risk.pair_candidate == cand
        reveal = np.full(psi.shape[0], t_steps + 1)
        reveal[risk.pair_psi[mine]] = risk.pair_reveal_step[mine]
        close = np.zeros(psi.shape[0], dtype=bool)
        close[risk.pair_psi[mine]] = True
        for p in np.flatnonzero(close):
            ax.plot(psi[p, :, 0], psi[p, :, 1], color="#bbbbbb", lw=0.5, zorder=1)
        sc = ax.scatter(psi[close, 0, 0], psi[close, 0, 1], c=np.where(reveal[close] > t_steps, np.nan, reveal[close] * 0.1),
                        cmap="viridis", vmin=0, vmax=3, s=14, zorder=3, plotnonfinite=True)
        sc.cmap.set_bad("#888888")
        costly = risk.loss[cand] > 0
        ax.scatter(psi[costly, 0, 0], psi[costly, 0, 1], s=60, facecolors="none", edgecolors="red", lw=0.8, zorder=4,
                   label="still costs loss")
        ax.scatter(psi[~close, 0, 0], psi[~close, 0, 1], s=3, c="#bbbbbb", zorder=2, label="Psi that cannot conflict")
        ax.plot(ctx.states[cand, :, 0], ctx.states[cand, :, 1], "k-", lw=2, label="candidate")
        ax.add_patch(plt.Circle((10.0, -0.75), 0.25, color="tab:orange", zorder=5))
        ax.add_patch(plt.Circle((8.0, -0.75), 0.3, color="tab:blue", zorder=5))
        ax.set_title(f"{title}: rho = {risk.rho[cand]:.3f} (CVaR {risk.cvar[cand]:.3f})")
        ax.set_ylabel("y [m]")
        ax.set_xlim(6.0, 22.0)
    axes[1].set_xlabel("x [m]")
    fig.colorbar(sc, ax=axes, label="seen by this candidate at t [s] (grey: never)")
    axes[0].legend(loc="upper right", fontsize=7, ncol=2)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    print(f"wrote {out}: peek rho {risk.rho[peek]:.3f}, blind rho {risk.rho[blind]:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
