"""Repulsive fields: they grow toward each obstacle and point away from it (the radial gantry
field in all three of the paper's regions); the literal Eq. (20) shows its documented asymmetry."""

import numpy as np
import pytest

from apf_mj.fields import LiteralGantryField, RadialGantryField, SphereField, gantry_region
from apf_mj.obstacles import Gantry, Sphere

GANTRY = Gantry(
    center=(0.65, 0.6, 0.2), axis=(0, 1, 0), bore_radius=0.5, outer_radius=0.9, length=0.5
)
SPHERE = Sphere(center=(0.45, 0.4, 0.1), radius=0.3)


def _force(field, p, radius=0.0):
    p = np.atleast_2d(p)
    clear = field.distance(p) - radius
    return field.force(p, clear, np.full(len(p), radius), 1.0)[0]


def _local(x, y, z):
    return GANTRY.from_local(np.array([x, y, z]))


def test_sphere_force_points_away_and_grows():
    """Eq. (12) with the repelling sign: along (P_cr - centre), larger when nearer."""
    field = SphereField(SPHERE)
    rng = np.random.default_rng(0)
    for _ in range(50):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        far = SPHERE.center + u * (SPHERE.radius + 0.08)
        near = SPHERE.center + u * (SPHERE.radius + 0.02)
        f_far, f_near = _force(field, far), _force(field, near)
        assert np.allclose(f_near / np.linalg.norm(f_near), u)
        assert np.linalg.norm(f_near) > np.linalg.norm(f_far)
        assert np.linalg.norm(f_near) == pytest.approx(1 / 0.02)


# One point per region, and where "away" is, in the gantry frame (local z = bore axis).
REGION_POINTS = [
    (1, (0.45, 0.0, 0.0), (-1, 0, 0)),  # inside the bore, near the +x wall
    (1, (-0.45, 0.0, 0.0), (1, 0, 0)),  # inside the bore, near the -x wall
    (1, (0.0, 0.42, 0.1), (0, -1, 0)),  # near the +y wall
    (2, (0.7, 0.0, -0.3), (0, 0, -1)),  # in front of the front face, over the ring
    (2, (0.0, -0.7, 0.32), (0, 0, 1)),  # behind the back face
    (3, (0.46, 0.0, -0.28), None),  # in front of the face, inside the bore's extension
]


@pytest.mark.parametrize("region, local, away", REGION_POINTS)
def test_radial_gantry_force_points_away_in_every_region(region, local, away):
    field = RadialGantryField(GANTRY)
    p = _local(*local)
    assert gantry_region(GANTRY, p[None])[0] == region
    f = _force(field, p)
    f_local = f @ GANTRY.rotation
    # Away: moving along the force increases the distance to the gantry.
    step = 1e-4 * f / np.linalg.norm(f)
    assert GANTRY.distance(p + step) > GANTRY.distance(p)
    if away is not None:
        assert np.allclose(f_local / np.linalg.norm(f_local), away, atol=1e-9)
    else:  # region 3: from the bore's front edge toward the point (Eq. 23's |dX|)
        assert f_local[0] < 0 and f_local[2] < 0


@pytest.mark.parametrize("region, local, away", REGION_POINTS)
def test_gantry_force_grows_toward_the_gantry(region, local, away):
    """Moving the point toward the nearest gantry surface increases the force magnitude (for
    the literal field too, except near the -x wall: see the asymmetry test)."""
    fields = [RadialGantryField(GANTRY)]
    if local[0] >= 0:
        fields.append(LiteralGantryField(GANTRY))
    for field in fields:
        p = _local(*local)
        n = GANTRY.normals(p[None])[0]
        d = GANTRY.distance(p)
        nearer = p - 0.5 * d * n
        assert np.linalg.norm(_force(field, nearer)) > np.linalg.norm(_force(field, p))


def test_literal_eq20_is_asymmetric_as_printed():
    """Eq. (20) literally: near the -x wall the x push points toward that wall (F_x = -k/0.9 at
    X = -0.4), and on the y = 0 line it still pushes along y. The radial field does neither."""
    lit, rad = LiteralGantryField(GANTRY), RadialGantryField(GANTRY)
    p = _local(-0.4, 0.0, 0.0)
    f_lit = _force(lit, p) @ GANTRY.rotation
    f_rad = _force(rad, p) @ GANTRY.rotation
    assert f_lit[0] < 0  # toward the -x wall it is near
    assert f_lit[1] != 0.0  # a y push on the y = 0 line
    assert f_rad[0] > 0 and abs(f_rad[1]) < 1e-12
    assert f_lit[0] == pytest.approx(-1 / 0.9)
    # ... and it weakens as the point nears that wall.
    nearer = _local(-0.45, 0.0, 0.0)
    assert np.linalg.norm(_force(lit, nearer)) < np.linalg.norm(_force(lit, p))


def test_literal_front_face_matches_eq21():
    """Region 2: F = k / |Z| along the face normal (Eq. 21, 22), |Z| from the face."""
    lit = LiteralGantryField(GANTRY)
    p = _local(0.7, 0.0, -0.25 - 0.05)
    f = _force(lit, p) @ GANTRY.rotation
    assert np.allclose(f, [0, 0, -1 / 0.05])


def test_radial_force_is_symmetric_about_the_axis():
    rad = RadialGantryField(GANTRY)
    for ang in np.linspace(0, 2 * np.pi, 13):
        p = _local(0.4 * np.cos(ang), 0.4 * np.sin(ang), 0.05)
        f = _force(rad, p) @ GANTRY.rotation
        assert np.allclose(f, [-np.cos(ang) * 10, -np.sin(ang) * 10, 0], atol=1e-9)


def test_gantry_normals_match_the_distance_gradient():
    """Obstacle.normals is the finite-difference gradient of Obstacle.distance."""
    rng = np.random.default_rng(1)
    pts = GANTRY.from_local(rng.uniform([-1.1, -1.1, -0.6], [1.1, 1.1, 0.6], (300, 3)))
    h = 1e-6
    for obstacle in (GANTRY, SPHERE):
        n = obstacle.normals(pts)
        fd = np.column_stack(
            [
                (obstacle.distance(pts + h * e) - obstacle.distance(pts - h * e)) / (2 * h)
                for e in np.eye(3)
            ]
        )
        smooth = np.abs(np.linalg.norm(fd, axis=1) - 1) < 1e-4  # skip kinks (medial axis)
        assert smooth.mean() > 0.9
        assert np.abs(n[smooth] - fd[smooth]).max() < 1e-5
