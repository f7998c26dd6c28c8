"""A byte-deterministic PNG of ROC and PR curves (matplotlib Agg, pinned rc, no metadata).

Drawn on the Agg canvas directly (no pyplot, no global figure state) inside an ``rc_context``
of matplotlib's defaults plus fixed overrides, so a user's matplotlibrc cannot change the
bytes; the PNG carries no Software entry and no date (as the supervisor's report does).
"""

from __future__ import annotations

import io
from typing import Any

from simdat_ids.evaluation.external import Curves

DPI = 100
SIZE_IN = (10.0, 4.2)
RC_OVERRIDES: dict[str, Any] = {'font.family': 'sans-serif', 'font.sans-serif': ['DejaVu Sans'],
                'font.size': 9.0, 'axes.grid': True, 'grid.alpha': 0.3,
                'lines.linewidth': 1.3, 'svg.hashsalt': 'simdat', 'path.simplify': True}
COLOURS = ('#1f77b4', '#ff7f0e', '#2ca02c', '#9467bd', '#8c564b', '#e377c2', '#17becf')


def curves_png(named: dict[str, Curves], title: str) -> bytes:
    """ROC (left) and PR (right) of each named curve set, as PNG bytes."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rc: Any = {**dict(matplotlib.rcParamsDefault), **RC_OVERRIDES}
    with matplotlib.rc_context(rc=rc):
        fig = Figure(figsize=SIZE_IN, dpi=DPI)
        FigureCanvasAgg(fig)
        roc, pr = fig.subplots(1, 2)
        for k, (name, c) in enumerate(sorted(named.items())):
            colour = COLOURS[k % len(COLOURS)]
            roc.plot(c.fpr, c.tpr, color=colour, label=f'{name} (AUC {c.roc_auc:.4f})')
            pr.step(c.recall[1:], c.precision[1:], where='post', color=colour,
                    label=f'{name} (AP {c.pr_auc:.4f})')
        roc.plot([0, 1], [0, 1], color='#999999', linestyle=':', linewidth=0.8)
        roc.set(xlabel='false positive rate (per frame)', ylabel='true positive rate',
                xlim=(0, 1), ylim=(0, 1.02), title='ROC')
        pr.set(xlabel='recall (per frame)', ylabel='precision', xlim=(0, 1), ylim=(0, 1.02),
               title='Precision-recall')
        for ax in (roc, pr):
            ax.legend(loc='lower right')
        fig.suptitle(title, fontsize=9)
        fig.tight_layout()
        buffer = io.BytesIO()
        fig.savefig(buffer, format='png', dpi=DPI, metadata={'Software': None})
    return buffer.getvalue()


def roc_grid_png(panels: dict[str, dict[str, Curves]], title: str, columns: int = 3) -> bytes:
    """One ROC panel per key of ``panels`` (e.g. per attack type), each with its named curves
    (e.g. per detector; a detector keeps its colour across panels), as PNG bytes."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    names = sorted({name for curves in panels.values() for name in curves})
    colour = {name: COLOURS[k % len(COLOURS)] for k, name in enumerate(names)}
    rows = max(1, -(-len(panels) // columns))
    rc: Any = {**dict(matplotlib.rcParamsDefault), **RC_OVERRIDES}
    with matplotlib.rc_context(rc=rc):
        fig = Figure(figsize=(4.0 * columns, 3.4 * rows), dpi=DPI)
        FigureCanvasAgg(fig)
        axes = fig.subplots(rows, columns, squeeze=False).ravel()
        order = sorted(panels, key=lambda p: (p.startswith('ROAD'), p))  # simulated first
        for ax, panel in zip(axes, order, strict=False):
            curves = panels[panel]
            for name, c in sorted(curves.items()):
                ax.plot(c.fpr, c.tpr, color=colour[name], label=f'{name} ({c.roc_auc:.3f})')
            ax.plot([0, 1], [0, 1], color='#999999', linestyle=':', linewidth=0.8)
            ax.set(xlim=(0, 1), ylim=(0, 1.02), title=panel, xlabel='FPR (per frame)',
                   ylabel='TPR')
            ax.legend(loc='lower right', fontsize=7, title='ROC AUC', title_fontsize=7)
        for ax in axes[len(panels):]:
            ax.set_axis_off()
        fig.suptitle(title, fontsize=9)
        fig.tight_layout()
        buffer = io.BytesIO()
        fig.savefig(buffer, format='png', dpi=DPI, metadata={'Software': None})
    return buffer.getvalue()
