"""predict_motion's planar fast path equals its 3D forward-kinematics path."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import kinematics as K


@settings(max_examples=40, deadline=None)
@given(n=st.integers(2, 20), seed=st.integers(0, 2**31 - 1), regime=st.sampled_from(["screw", "wheel"]))
def test_planar_fast_path_matches_3d_path(n: int, seed: int, regime: str) -> None:
    rng = np.random.default_rng(seed)
    geometry = K.PAPER_ROBOT.with_segments(n)
    planar = np.zeros((n - 1, 2))
    planar[:, 1] = rng.uniform(-1.5, 1.5, n - 1)
    # A pitch of 1e-12 rad is geometrically nothing but sends the call through 3D forward kinematics.
    nudged = planar.copy()
    nudged[0, 0] = 1e-12
    speeds = rng.uniform(-5, 5, n)
    fast = K.predict_motion(geometry, planar, speeds, regime)
    full = K.predict_motion(geometry, nudged, speeds, regime)
    np.testing.assert_allclose(fast.segment_positions, full.segment_positions, atol=1e-9)
    np.testing.assert_allclose(fast.twist, full.twist, atol=1e-7)
