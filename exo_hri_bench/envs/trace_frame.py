"""Frames of an episode's traces, for envs without a camera (the reduced paper env): ω against ω_d,
and E against E_eff, over the episode so far, drawn with matplotlib's Agg backend into an RGB array."""

from __future__ import annotations

import numpy as np


class TraceFrames:
    """Draws ``rgb_array`` frames of (t, ω, ω_d, E, E_eff); one figure, reused for every frame. The axes
    are drawn once and only the lines per frame (blitting); the energy axis doubles its range when a
    trace leaves it, which redraws everything."""

    def __init__(self, width: int = 480, height: int = 360, duration_s: float = 30.0,
                 omega_range: tuple[float, float] = (0.0, 3.0)) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        dpi = 80
        self._fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
        self._canvas = FigureCanvasAgg(self._fig)
        self._ax_w, self._ax_e = self._fig.subplots(2, 1, sharex=True)
        (self._omega,) = self._ax_w.plot([], [], label="ω (gait)")
        (self._omega_d,) = self._ax_w.plot([], [], "--", label="ω_d (hidden from the agent)")
        (self._energy,) = self._ax_e.plot([], [], label="E (user)")
        (self._e_eff,) = self._ax_e.plot([], [], label="E_eff (agent)")
        self._ax_w.set_xlim(0.0, duration_s)
        self._ax_w.set_ylim(*omega_range)
        self._ax_w.set_ylabel("rad/s")
        self._ax_e.set_ylabel("J")
        self._ax_e.set_xlabel("t (s)")
        for ax in (self._ax_w, self._ax_e):
            ax.legend(loc="upper left", fontsize=7)
        self._fig.subplots_adjust(left=0.14, right=0.97, top=0.97, bottom=0.13, hspace=0.12)
        self.width, self.height = width, height
        self._e_lim = 1.0
        self._background = None

    def draw(self, t, omega, omega_d, energy, e_eff) -> np.ndarray:
        """One (height, width, 3) uint8 frame of the traces given (equal-length sequences)."""
        lines = ((self._omega, omega), (self._omega_d, omega_d), (self._energy, energy), (self._e_eff, e_eff))
        for line, y in lines:
            line.set_data(t, y)
        values = np.abs(np.concatenate([np.asarray(energy, float), np.asarray(e_eff, float), [0.0]]))
        peak = float(values[np.isfinite(values)].max())
        if peak > self._e_lim or self._background is None:
            while self._e_lim < peak:
                self._e_lim *= 2.0
            self._ax_e.set_ylim(-self._e_lim, self._e_lim)
            for line, _ in lines:
                line.set_visible(False)
            self._canvas.draw()
            self._background = self._canvas.copy_from_bbox(self._fig.bbox)
            for line, _ in lines:
                line.set_visible(True)
        self._canvas.restore_region(self._background)
        for line, _ in lines:
            line.axes.draw_artist(line)
        rgba = np.asarray(self._canvas.buffer_rgba())
        return np.array(rgba[: self.height, : self.width, :3])
