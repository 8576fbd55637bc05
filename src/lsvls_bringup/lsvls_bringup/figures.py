"""The report's PNG figures (110 dpi) -- the only module that imports matplotlib.

Drawn from the evaluation window's truth and estimate (``lsvls_bringup.evaluation.Series``:
world frame ``map``, time axis in s from the first estimate sample) and the camera schedule
(receive time s, awake camera ids): the awake cameras over time (paper Fig. 6b), truth vs
estimate of the six signals (Fig. 7), amplitude-normalised relative errors over time
(Fig. 8), and the trajectory from above with the camera footprints on the marker plane.
A figure that cannot be drawn is skipped with its reason.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from lsvls_bringup.evaluation import errors, MIN_AMPLITUDE, Series, SIGNALS, UNITS
from lsvls_bringup.report_markdown import fmt
from lsvls_bringup.run_data import ACTIVE
from lsvls_bringup.run_evaluation import finite_number
from lsvls_core.rig import Site


def _save(fig, out: Path, name: str) -> str:
    """Write ``fig`` as out/name (PNG, 110 dpi), close it, return ``name``."""
    import matplotlib.pyplot as plt
    fig.tight_layout()
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    return name


def _fig7(plt, site: Site, truth: Series, est: Series, sched: list):
    if not est.t.size:
        return 'no samples in the evaluation window'
    t = est.t - est.t[0]
    fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    for ax, name in zip(axes.T.ravel(), SIGNALS):
        ax.plot(t, truth.signal(name), 'k-', lw=1.2, label='truth')
        ax.plot(t, est.signal(name), '--', color='purple', lw=1.0, label='estimate')
        ax.set_ylabel(f'{name} [{UNITS[name]}]')
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc='upper right')
    for ax in axes[-1]:
        ax.set_xlabel('time [s]')
    no_truth = '' if np.isfinite(truth.x).any() else ' -- no ground truth'
    fig.suptitle(f'Truth vs estimate (paper Fig. 7){no_truth}')
    return fig


def _fig8(plt, site: Site, truth: Series, est: Series, sched: list):
    if not est.t.size:
        return 'no samples in the evaluation window'
    if not np.isfinite(truth.x).any():
        return 'no ground truth in the evaluation window'
    t = est.t - est.t[0]
    fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    for ax, name in zip(axes.T.ravel(), SIGNALS):
        true = truth.signal(name)
        finite = np.isfinite(true)
        peak = float(np.max(np.abs(true[finite]))) if finite.any() else math.nan
        floor = MIN_AMPLITUDE[name]
        if finite_number(peak) and peak >= floor and peak > 0.0:
            ax.plot(t, 100.0 * np.abs(errors(truth, est, name)) / peak, lw=0.8)
        else:
            ax.text(0.5, 0.5, f'n/a: amplitude {fmt(peak)} {UNITS[name]} below the '
                    f'{floor:g} {UNITS[name]} floor', transform=ax.transAxes, ha='center',
                    va='center')
        ax.set_ylabel(f'|e| / peak |{name}| [%]')
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel('time [s]')
    fig.suptitle('Relative errors over time (paper Fig. 8, amplitude-normalised)')
    return fig


def _fig6b(plt, site: Site, truth: Series, est: Series, sched: list):
    if not sched:
        return f'no {ACTIVE} messages in the bag'
    fig, ax = plt.subplots(figsize=(11, 5))
    t_ref = est.t[0] if est.t.size else sched[0][0]
    ends = [s[0] for s in sched[1:]] + [max(est.t[-1] if est.t.size else sched[-1][0],
                                            sched[-1][0])]
    for (start, ids), end in zip(sched, ends):
        for cam in ids:
            ax.barh(cam, end - start, left=start - t_ref, height=0.7, color='tab:blue')
    ax.set_yticks(list(site.camera_ids))
    ax.set_xlabel('time [s]')
    ax.set_ylabel('camera')
    ax.set_title('Awake cameras over time (paper Fig. 6b)')
    ax.grid(alpha=0.3, axis='x')
    return fig


def _top_view(plt, site: Site, truth: Series, est: Series, sched: list):
    fig, ax = plt.subplots(figsize=(7.5, 7.5))
    for cam in site.cameras:
        fp = cam.footprint(site.route.height)
        ring = np.vstack([fp, fp[:1]])
        ax.plot(ring[:, 0], ring[:, 1], '-', lw=0.6,
                color='tab:orange' if cam.camera_id % 2 else 'tab:green')
        ax.text(cam.position[0], cam.position[1], str(cam.camera_id), fontsize=7)
    ax.plot(truth.x, truth.y, 'k-', lw=1.2, label='truth')
    ax.plot(est.x, est.y, '--', color='purple', lw=1.0, label='estimate')
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.legend()
    ax.set_title('Trajectory from above; camera footprints on the marker plane')
    return fig


#: (file name, drawer): a drawer returns a matplotlib figure, or why it cannot draw one.
FIGURES = (('fig7_truth_vs_estimate.png', _fig7), ('fig8_relative_errors.png', _fig8),
           ('fig6b_camera_schedule.png', _fig6b), ('top_view.png', _top_view))


def draw_figures(out: Path, site: Site, truth: Series, est: Series, sched: list
                 ) -> tuple[list[str], dict[str, str]]:
    """Write the figures that can be drawn into ``out``: (names written, name -> why not)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    names, skipped = [], {}
    for name, draw in FIGURES:
        try:
            fig = draw(plt, site, truth, est, sched)
            if isinstance(fig, str):
                skipped[name] = fig
            else:
                names.append(_save(fig, out, name))
        except Exception as exc:  # noqa: BLE001 - a figure must not stop the report
            plt.close('all')
            skipped[name] = f'drawing it failed ({type(exc).__name__}: {exc})'
    return names, skipped
