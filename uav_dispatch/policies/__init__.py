"""Policies: the oracle dispatch rule and naive dispatchers, flight policies, learned models.

- :mod:`~uav_dispatch.policies.dispatch`: dispatch rules for ``uav_dispatch/Dispatch-v0``
  (:class:`OraclePolicy`, the paper's rule, and the naive baselines), :func:`make_policy`.
- :mod:`~uav_dispatch.policies.flight`: flight policies for ``uav_dispatch.fleet_v0``
  (:class:`OracleFlightPolicy` follows the planner's waypoints).
- :mod:`~uav_dispatch.policies.learned`: stable-baselines3 models as policies (the ``sb3:``
  scheme; needs the ``rl`` extra).
"""

from uav_dispatch.policies.dispatch import (
    POLICIES,
    DispatchPolicy,
    NearestIdlePolicy,
    NearestStraightLinePolicy,
    OraclePolicy,
    RandomPolicy,
    make_policy,
    register_policy,
)
from uav_dispatch.policies.flight import (
    FLIGHT_POLICIES,
    FlightPolicy,
    OracleFlightPolicy,
    make_flight_policy,
    run_episode,
)

__all__ = [
    "FLIGHT_POLICIES",
    "POLICIES",
    "DispatchPolicy",
    "FlightPolicy",
    "NearestIdlePolicy",
    "NearestStraightLinePolicy",
    "OracleFlightPolicy",
    "OraclePolicy",
    "RandomPolicy",
    "make_flight_policy",
    "make_policy",
    "register_policy",
    "run_episode",
]
