"""Matplotlib figures on the object API: a :class:`~matplotlib.figure.Figure` on its own Agg canvas.

Library code must not switch the process's plotting backend (``matplotlib.use``) or register figures
with pyplot under a user's notebook; a figure with a
:class:`~matplotlib.backends.backend_agg.FigureCanvasAgg` draws to files and to pixel buffers with no
display and nothing to close. Matplotlib is imported on first use (``dirigid list`` does not load it).
"""

from __future__ import annotations

import numpy as np


def figure(width: float, height: float, *, layout: str | None = "constrained", dpi: float | None = None):
    """A ``width`` x ``height`` [inch] figure on an Agg canvas (``layout``: matplotlib's layout engine)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout=layout, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def subplots(width: float, height: float, nrows: int = 1, ncols: int = 1, *, layout: str | None = "constrained",
             **kwargs):
    """``(figure, axes)`` as ``pyplot.subplots`` returns them (``kwargs``: ``sharex``, ``squeeze``,
    ``gridspec_kw`` ...)."""
    fig = figure(width, height, layout=layout)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def pixels(fig) -> np.ndarray:
    """The drawn figure as an ``(H, W, 3)`` uint8 RGB image (H, W: its size in inches times its dpi)."""
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def save_image(path, image: np.ndarray) -> None:
    """An ``(H, W, 3)`` RGB image as a PNG file, pixel for pixel."""
    import matplotlib.image

    matplotlib.image.imsave(path, image)
