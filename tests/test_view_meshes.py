"""Meshes of the view: watertight, handedness of the helix, the 22 deg pitch angle measured from the mesh."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.view import meshes
from kinematics import PAPER_ROBOT
from kinematics.limits import doll_limit_set, robot_limit_set


def _blade_root_helix(mesh, geometry):
    """(phi unwrapped, x) of one blade's root-edge vertices (radius at the blade root), sorted along the sweep."""
    r = np.hypot(mesh.vertices[:, 1], mesh.vertices[:, 2])
    root = np.isclose(r, geometry.screw_radius_m * meshes.BLADE_ROOT_EMBED, atol=1e-9)
    v = mesh.vertices[root]
    # Vertices come in sweep order per blade; take the first blade (first half of the root vertices).
    v = v[: len(v) // geometry.screw_starts]
    phi = np.unwrap(np.arctan2(v[:, 2], v[:, 1]))
    return phi, v[:, 0]


@pytest.mark.parametrize("handedness", [1, -1])
def test_screw_is_watertight_and_sized(handedness: int) -> None:
    g = PAPER_ROBOT
    m = meshes.screw_body_mesh(g, handedness)
    assert m.is_watertight
    r = np.hypot(m.vertices[:, 1], m.vertices[:, 2])
    assert r.max() == pytest.approx(g.blade_tip_radius_m, abs=2e-4)
    assert m.bounds[1, 0] - m.bounds[0, 0] == pytest.approx(g.body_length_m, abs=1e-9)
    # The shell is 128 mm across.
    shell = meshes.trimesh.creation.cylinder(radius=g.screw_radius_m, height=1.0, sections=48)
    assert 2 * np.hypot(shell.vertices[:, 0], shell.vertices[:, 1]).max() == pytest.approx(0.128, abs=1e-6)


@pytest.mark.parametrize("handedness", [1, -1])
def test_helix_handedness_and_pitch_measured_from_the_mesh(handedness: int) -> None:
    g = PAPER_ROBOT
    m = meshes.screw_body_mesh(g, handedness)
    # Each blade is a separate closed body; measure the first blade's root edge.
    bodies = m.split(only_watertight=True)
    blades = [b for b in bodies if np.hypot(b.vertices[:, 1], b.vertices[:, 2]).max() > g.screw_radius_m * 1.01]
    assert len(blades) == g.screw_starts
    for blade in blades:
        r = np.hypot(blade.vertices[:, 1], blade.vertices[:, 2])
        root = blade.vertices[np.isclose(r, g.screw_radius_m * meshes.BLADE_ROOT_EMBED, atol=1e-9)]
        # One root edge: the leading side of the blade (the smaller x at each angle).
        phi = np.arctan2(root[:, 2], root[:, 1])
        order = np.argsort(root[:, 0])
        slope, _ = np.polyfit(np.unwrap(phi[order]), root[order, 0], 1)
        # A right-handed blade advances +x as the material angle grows about +x.
        assert np.sign(slope) == handedness
        lead = abs(slope) * 2 * math.pi
        assert lead == pytest.approx(g.screw_lead_m, rel=0.02)
        # Helix angle from the cross-section plane at the shell radius: 22 deg.
        pitch = math.degrees(math.atan(lead / (2 * math.pi * g.screw_radius_m)))
        assert pitch == pytest.approx(math.degrees(g.screw_pitch_angle_rad), abs=0.3)
        assert pitch == pytest.approx(22.0, abs=0.3)


def test_rotating_a_right_handed_screw_moves_its_pattern_backwards() -> None:
    """A +w spin of a right-handed screw sweeps the blade crossing the top line towards -x (the body advances +x)."""
    g = PAPER_ROBOT
    delta = 0.2
    top = 0.0  # material angle of the +y line
    x_before = meshes.helix_axial_position(top, g.screw_lead_m, 1)
    x_after = meshes.helix_axial_position(top - delta, g.screw_lead_m, 1)  # material now at the +y line
    assert x_after < x_before


def test_other_meshes_are_watertight() -> None:
    g = PAPER_ROBOT
    assert meshes.ujoint_half_mesh(g, 1).is_watertight
    assert meshes.ujoint_half_mesh(g, -1).is_watertight
    assert meshes.head_camera_mesh(g).is_watertight
    assert meshes.ray_mesh(0.1, 0.004).is_watertight
    for limit_set in (doll_limit_set(g), robot_limit_set(g)):
        cone = meshes.limit_cone_mesh(limit_set.boundary_directions(48), 0.1)
        assert cone.is_watertight
    # The doll's cone opens 75 deg from the joint axis.
    rim = doll_limit_set(g).boundary_directions(48)
    assert math.degrees(np.arccos(rim[:, 0]).max()) == pytest.approx(75.0, abs=0.5)


def test_bad_handedness_is_refused() -> None:
    with pytest.raises(ValueError, match="handedness"):
        meshes.screw_body_mesh(PAPER_ROBOT, 0)
