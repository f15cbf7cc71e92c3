"""Contact observers for free-floating orbital robots (Cavenago et al. 2021), and the
state estimators and contact detection/isolation blocks around them."""

from observers.attitude_mekf import AttitudeFilterParameters, AttitudeMEKF
from observers.base_joints_observer import BaseJointsObserver
from observers.base_velocity_kalman import BaseVelocityKalmanFilter, KalmanFilterParameters
from observers.centroid_joints_observer import CentroidJointsObserver
from observers.contact_detector import ContactDetector
from observers.contact_isolation import ContactLocator, IsolationResult
from observers.contact_isolator import ContactIsolator
from observers.dynamics import CentroidalTerms, FreeFloatingDynamics, centroidal_terms
from observers.momentum_observer import MomentumObserver, ObserverGains
from observers.wrench_estimator import WrenchEstimator

OBSERVER_KINDS = {"base_joints": BaseJointsObserver, "centroid_joints": CentroidJointsObserver}

__all__ = ["AttitudeFilterParameters", "AttitudeMEKF", "BaseJointsObserver", "BaseVelocityKalmanFilter",
           "CentroidJointsObserver", "CentroidalTerms", "ContactDetector", "ContactIsolator", "ContactLocator",
           "FreeFloatingDynamics", "IsolationResult", "KalmanFilterParameters", "MomentumObserver",
           "OBSERVER_KINDS", "ObserverGains", "WrenchEstimator", "centroidal_terms"]
