"""Contact observers for free-floating orbital robots (Cavenago et al. 2021), and the
state estimators and contact detection/isolation blocks around them."""

from observers.filters.attitude_mekf import AttitudeFilterParameters, AttitudeMEKF
from observers.momentum.base_joints_observer import BaseJointsObserver
from observers.filters.base_velocity_kalman import BaseVelocityKalmanFilter, KalmanFilterParameters
from observers.momentum.centroid_joints_observer import CentroidJointsObserver
from observers.contacts.detector import ContactDetector
from observers.contacts.isolation import ContactLocator, IsolationResult, KnownContact, PairResult
from observers.contacts.isolator import ContactIsolator
from observers.dynamics import CentroidalTerms, FreeFloatingDynamics, centroidal_terms
from observers.momentum.momentum_observer import MomentumObserver, ObserverGains
from observers.momentum.contact_forces_estimator import ContactForcesEstimator
from observers.momentum.wrench_estimator import WrenchEstimator

OBSERVER_KINDS = {"base_joints": BaseJointsObserver, "centroid_joints": CentroidJointsObserver}

__all__ = ["AttitudeFilterParameters", "AttitudeMEKF", "BaseJointsObserver", "BaseVelocityKalmanFilter",
           "CentroidJointsObserver", "CentroidalTerms", "ContactDetector", "ContactForcesEstimator", "ContactIsolator",
           "ContactLocator", "FreeFloatingDynamics", "IsolationResult", "KalmanFilterParameters", "KnownContact",
           "MomentumObserver", "PairResult",
           "OBSERVER_KINDS", "ObserverGains", "WrenchEstimator", "centroidal_terms"]
