"""Contact detection and isolation on any link (Sect. 5): the detector, the locator and its
uncertainty, the isolation block, residual-noise calibration, and the links' collision shapes."""
