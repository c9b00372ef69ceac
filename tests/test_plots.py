"""Figures: colours per robot and group, the formed orbits, the drawn window, the files."""

import colorsys

import numpy as np
import pytest
from simcache import simulated, until

from dgvf.core import plots
from dgvf.core.scenario import load


def hue(c):
    return colorsys.rgb_to_hsv(*c[:3])[0]


def test_one_colour_per_robot_in_shades_of_a_hue_per_group():
    one = plots.robot_colors(load("paper-enclosing"))
    assert len(one) == 10 and len({tuple(c) for c in one}) == 10
    s = load("paper-circumnavigation")  # three groups of nine
    colors = plots.robot_colors(s)
    assert len({tuple(c) for c in colors}) == s.count
    hues = [[hue(colors[i]) for i in range(g.start, g.stop)] for g in s.groups]
    for h in hues:
        assert np.ptp(h) < 0.08  # shades of one hue
    assert min(abs(np.mean(a) - np.mean(b)) for a, b in [(hues[0], hues[1]), (hues[1], hues[2]),
                                                         (hues[0], hues[2])]) > 0.1
    target = np.array(plots.matplotlib.colors.to_rgb(plots.TARGET))
    assert min(np.linalg.norm(np.array(c[:3]) - target) for c in colors) > 0.25


def test_formed_orbits_one_per_distinct_centre():
    r = until(simulated("table1-case3"), 30.0)
    orbits = plots.formed_orbits(r, merge=0.01)
    assert [g.name for g, _, _ in orbits] == ["lead", "middle", "rear"]
    centres = np.array([c for _, c, _ in orbits])
    # the rings are 12 and 24 behind the target along its path, the first one on the target
    assert np.linalg.norm(centres[0] - r.target[-1]) < 1e-3
    assert np.all(np.diff(centres[:, 0]) < -8.0)
    for _, c, pts in orbits:  # circles of radius 5 around their centres
        assert np.allclose(np.linalg.norm(pts - c, axis=1), 5.0)


@pytest.mark.parametrize("name, cut", [("paper-enclosing", True), ("table1-case1", False)])
def test_trajectories_stop_once_an_orbit_only_repeats(name, cut):
    r = until(simulated(name), 30.0)
    j = plots.draw_window(r)
    assert (j < len(r.times) - 1) == cut
    if cut:  # the robots are on their paths by then
        assert r.path_max[j] < 0.05 * plots.scene_size(r.positions.reshape(-1, 3))


def test_the_figures_of_a_3d_run_with_three_behaviours(tmp_path):
    r = until(simulated("enclosing-wave"), 15.0)
    paths = plots.write_all(r, tmp_path)
    assert [p.name for p in paths] == ["trajectories.png", "final.png", "errors.png"]
    for p in paths:
        png = p.read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 40_000
    # the third behaviour's displacement is the wave: (0, 0, 3 sin w3)
    extra = plots.extra_displacements(r)
    w3 = r.coordinates[-1][2]
    assert np.allclose(extra[:, 2], 3.0 * np.sin(w3)) and np.allclose(extra[:, :2], 0.0)
