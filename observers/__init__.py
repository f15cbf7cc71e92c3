"""Contact observers for free-floating orbital robots (Cavenago et al. 2021)."""

from observers.base_joints_observer import BaseJointsObserver
from observers.centroid_joints_observer import CentroidJointsObserver
from observers.dynamics import CentroidalTerms, FreeFloatingDynamics, centroidal_terms
from observers.momentum_observer import MomentumObserver, ObserverGains

OBSERVER_KINDS = {"base_joints": BaseJointsObserver, "centroid_joints": CentroidJointsObserver}

__all__ = ["BaseJointsObserver", "CentroidJointsObserver", "CentroidalTerms",
           "FreeFloatingDynamics", "MomentumObserver", "ObserverGains", "OBSERVER_KINDS",
           "centroidal_terms"]
