"""Figures that mirror the paper's: figures of one rollout's trace (Fig. 4a, 4b, S3;
:mod:`.trace_figures`), campaign figures (Fig. 5a, 5b, 6, Table S6), the pendulum sweep
(Fig. S2) and offscreen video of a MuJoCo rollout.

Each plotting function writes PNG and PDF files and returns a
:class:`~morti_lab.plots.figure.Plotted` holding the arrays it drew; matplotlib (Agg) and MuJoCo
are imported inside functions only.
"""
