"""What a run shows and writes: time series and metrics, paper-style figures, Meshcat replay,
and the truth of a run recomputed from its logs."""
