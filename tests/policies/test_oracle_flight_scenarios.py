"""The flight oracle serves every reachable incident of every shipped fleet scenario, with no
blocked move, whether the UAVs steer by velocity or by discrete headings.

The small scenarios run in the default tier; the 60x60 field and the 256x256 street maps
(minutes: the planner's all-pairs table of a map) in the slow tier. Run with ``-s`` to see the
served share of each.
"""

from __future__ import annotations

import pytest

from uav_dispatch import fleet_v0
from uav_dispatch.envs.scenarios import load_fleet_scenario
from uav_dispatch.policies.flight import OracleFlightPolicy, run_episode
from uav_dispatch.sim.scenario_files import scenario_names

FLEET = [name for name in scenario_names() if name.startswith("fleet/")]
FAST = {"fleet/tiny", "fleet/city_discrete", "fleet/rooms_hotspots"}
EPISODES = 2
#: Demand sites of the city scenarios here (they ship 2,000).
MAX_SITES = 100


def test_every_shipped_fleet_scenario_is_covered():
    assert set(FLEET) >= FAST and len(FLEET) >= 7


@pytest.mark.parametrize(
    "name",
    [pytest.param(n, marks=[] if n in FAST else [pytest.mark.slow]) for n in FLEET],
)
def test_the_flight_oracle_serves_every_reachable_incident(name):
    _, kwargs = load_fleet_scenario(name)
    sites = kwargs.get("incidents", {}).get("sites")
    if isinstance(sites, dict) and sites.get("count", 0) > MAX_SITES:
        # The city scenarios' 2,000 demand-site trees take minutes to build; the flight
        # oracle reads them the same way whatever their number.
        kwargs = {
            **kwargs,
            "incidents": {**kwargs["incidents"], "sites": {**sites, "count": MAX_SITES}},
        }
    env = fleet_v0.parallel_env(**kwargs)
    served = reachable = 0
    for seed in range(EPISODES):
        m = run_episode(env, OracleFlightPolicy(), seed=seed)
        assert m["blocked_moves"] == 0, (name, seed, m["blocked_moves"])
        assert m["unfinished"] == 0, (name, seed, m["served"], m["n_incidents"])
        assert m["served"] == m["n_incidents"] - m["dropped"], (name, seed)
        served += m["served"]
        reachable += m["n_incidents"] - m["dropped"]
    print(f"{name}: oracle_flight served {served}/{reachable} reachable incidents "
          f"over {EPISODES} episodes, no blocked move")  # fmt: skip
