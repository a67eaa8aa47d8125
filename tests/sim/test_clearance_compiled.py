"""clearance_time's compiled scan and refinement (flight_events._clearance_scan, _brentq)
give the Python closure's clearance bit for bit."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hop_sim import config, scenario
from hop_sim.model.terrain import make_terrain
from hop_sim.sim.dynamics import STATE_SIZE
from hop_sim.sim.flight import FreeFlight
from hop_sim.sim.flight_events import apex_time, clearance_time


class _PythonOnly:
    """The terrain without its compiled arguments: clearance_time then scans in Python."""

    def __init__(self, terrain) -> None:
        self.terrain = terrain

    def top_height_near(self, x_m: float, y_m: float, radius_m: float) -> float:
        return self.terrain.top_height_near(x_m, y_m, radius_m)


@pytest.mark.parametrize("preset", ["flat", "rocks_5_6cm"])
def test_the_compiled_clearance_is_the_python_one_bit_for_bit(preset):
    sim = scenario.build(config.load(None, [])).simulation
    terrain = make_terrain(preset, seed=0)
    rng = np.random.default_rng(7)
    rho, found = sim.hull_radius_m, 0
    for _ in range(60):
        # Take-offs from near the ground among the rocks, at the paper's hop speeds, tumbling.
        y0 = np.zeros(STATE_SIZE)
        y0[0:2] = rng.uniform(-1.0, 1.0, 2)
        y0[2] = rng.uniform(0.05, 0.12)
        y0[3:6] = rng.normal(0.0, 0.03, 3)
        y0[5] = abs(y0[5]) + 0.005
        y0[6:10] = Rotation.random(random_state=rng).as_quat()
        y0[10:13] = rng.normal(0.0, 0.5, 3)
        flight = FreeFlight.start(rng.uniform(0.0, 50.0), y0, sim.model, sim.gravity, None)
        t_end = apex_time(flight)
        compiled = clearance_time(flight, terrain, rho, t_end)
        python = clearance_time(flight, _PythonOnly(terrain), rho, t_end)
        assert (compiled is None) == (python is None)
        if compiled is not None:
            assert float(compiled).hex() == float(python).hex()
            found += 1
    assert found >= 50  # most flights clear before their apex, through brentq's refinement
