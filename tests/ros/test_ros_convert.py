"""The ROS messages the simulator publishes, built from states (``hop_sim.ros.convert``; the message
types are the colcon-built ``hop_msgs``)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hop_sim import config, scenario


def test_rover_state_twist_is_relative_to_the_spinning_terrain_and_body_rates_inertial():
    # A rover at rest on Bennu's equator turns with the frame: its twist (terrain frame, and
    # the Odometry's in base_link) is zero, as its pose does not move; its body rates are the
    # frame's spin, as a gyro on board would read them.
    sc = scenario.build(config.load(overrides=["gravity.model=point_mass", "gravity.body=bennu",
                                               "gravity.latitude_deg=0", "start.yaw_rad=0.7"]))
    y = sc.start_state()
    spin = sc.simulation.gravity.spin_rad_s
    from hop_sim.ros import convert

    state = convert.rover_state(12.5, y, [0.0] * 6, 4, 0, spin)
    w, b = state.twist.angular, state.body_rates
    assert max(abs(w.x), abs(w.y), abs(w.z)) < 1e-18
    rot = Rotation.from_quat(y[6:10]).as_matrix()
    assert [b.x, b.y, b.z] == pytest.approx(rot.T @ spin, abs=1e-18)
    assert abs(float(np.linalg.norm([b.x, b.y, b.z])) - float(np.linalg.norm(spin))) < 1e-18
    odometry = convert.odometry(state).twist.twist.angular
    assert max(abs(odometry.x), abs(odometry.y), abs(odometry.z)) < 1e-18
