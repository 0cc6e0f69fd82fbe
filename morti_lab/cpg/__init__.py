"""The CPG: oscillator network (S1-S2, S16-S17), gaits (Table S4), duty-factor phase warping
(S3-S4), hip and knee trajectories (S5-S12) and smooth parameter transitions (S13).
Depends on numpy alone."""
