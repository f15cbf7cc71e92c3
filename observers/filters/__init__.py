"""The state estimators of Sect. 6.2: the base-velocity Kalman filter (eqs. 37-38) and the
attitude MEKF, with the Kalman pieces they share."""
