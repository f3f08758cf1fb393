"""Lane change and ISO 3888-1 double lane change desired paths."""
import numpy as np
import pytest

from vvsteer.model import SteeringConfig, simulate
from vvsteer.model.manoeuvres import (ISO3888_1, LEAD_IN_M, ISO_MANOEUVRES, lane_boundaries, manoeuvre_path,
                                      manoeuvre_sections, peak_curvature_1_m, quintic_transition)
from vvsteer.model.manoeuvres import path_from_config


@pytest.mark.parametrize("name", ISO_MANOEUVRES)
def test_path_is_continuous_with_bounded_curvature(name):
    path = path_from_config(SteeringConfig(manoeuvre=name))
    assert path.name == name
    x = np.arange(0.0, path.length_m, 0.01)
    y = path.y(x)
    dx = path.dx_m
    kmax = peak_curvature_1_m(name)
    assert kmax < 0.035  # radius > 28 m
    # continuity: no jumps (|Δy| bounded by the steepest slope, 15/8·h/L ≤ 15/8·3.5/25, times the step)
    s_max = 15 / 8 * ISO3888_1["offset_m"] / (ISO3888_1["gap2_m"] if name == "double_lane_change" else ISO3888_1["gap1_m"])
    assert np.max(np.abs(np.diff(y))) <= s_max * 0.01 * 1.001
    # slope continuity / bounded curvature on the table itself
    tab = path.table_y_m
    slope = np.diff(tab) / dx
    assert np.max(np.abs(slope)) <= s_max * 1.001
    curv = np.diff(tab, 2) / dx ** 2
    assert np.max(np.abs(curv)) <= kmax * 1.01
    assert np.max(np.abs(np.diff(slope))) <= kmax * dx * 1.01  # slope changes by at most κ·dx per sample
    # the analytic bound is attained (so the check is not vacuous)
    assert np.max(np.abs(curv)) > 0.95 * kmax


@pytest.mark.parametrize("name", ISO_MANOEUVRES)
def test_geometry_follows_iso_3888_1(name):
    path = manoeuvre_path(SteeringConfig(manoeuvre=name))
    g = ISO3888_1
    entry = np.linspace(0, LEAD_IN_M + g["entry_m"], 50)
    assert np.all(path.y(entry) == 0.0)
    side0 = LEAD_IN_M + g["entry_m"] + g["gap1_m"]
    side = np.linspace(side0, side0 + g["side_m"], 50)
    assert np.allclose(path.y(side), g["offset_m"])
    X0, Y0, psi0 = path.start_state()
    assert (X0, Y0, psi0) == (0.0, 0.0, 0.0)
    if name == "double_lane_change":
        exit0 = side0 + g["side_m"] + g["gap2_m"]
        assert np.allclose(path.y(np.linspace(exit0, path.length_m, 50)), 0.0)
        assert g["entry_m"] + g["gap1_m"] + g["side_m"] + g["gap2_m"] + g["exit_m"] == 125.0
        assert len(lane_boundaries(name)) == 3
    else:
        assert np.allclose(path.y(np.linspace(side0, path.length_m, 50)), g["offset_m"])
        assert len(lane_boundaries(name)) == 2
    assert path.length_m == pytest.approx(manoeuvre_sections(name)[-1][1] + manoeuvre_sections(name)[-1][2])


def test_quintic_transition_is_c2():
    x = np.linspace(-1, 11, 12001)
    y = quintic_transition(x, 0.0, 10.0, 0.0, 2.0)
    d1 = np.gradient(y, x)
    d2 = np.gradient(d1, x)
    assert y[0] == 0 and y[-1] == 2.0
    assert abs(d1[np.searchsorted(x, 0.0)]) < 1e-3 and abs(d1[np.searchsorted(x, 10.0)]) < 1e-3
    assert np.max(np.abs(np.diff(d2))) < 1e-3  # curvature continuous
    assert np.max(np.abs(d2)) == pytest.approx(10 / np.sqrt(3) * 2 / 100, rel=1e-3)


@pytest.mark.parametrize("name", ISO_MANOEUVRES)
@pytest.mark.parametrize("driver", ["intermittent", "continuous"])
def test_manoeuvres_simulate(name, driver):
    res = simulate(SteeringConfig(manoeuvre=name, driver=driver), n_runs=3, seed=1)
    assert not res.diverged.any()
    assert np.all(res.J_path < 0.5) and np.all(res.J_path > 0)


def test_bad_input():
    with pytest.raises(ValueError, match="manoeuvre"):
        manoeuvre_sections("slalom")
    with pytest.raises(ValueError, match="length_m"):
        quintic_transition(0.0, 0.0, 0.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="manoeuvre"):
        SteeringConfig(manoeuvre="figure_eight")
    with pytest.raises(ValueError, match="vehicle_width_m"):
        lane_boundaries("lane_change", 0.0)


def test_curve_is_continuous_with_bounded_curvature_and_net_heading_change():
    from vvsteer.model.manoeuvres import CURVE, curve_heading_rad, curve_path

    path = path_from_config(SteeringConfig(manoeuvre="curve"))
    assert path.name == "curve"
    tab, dx = path.table_y_m, path.dx_m
    slope = np.diff(tab) / dx
    dpsi = np.radians(CURVE["heading_change_deg"])
    assert np.max(np.abs(np.diff(tab))) <= np.tan(dpsi) * dx * 1.001          # continuous
    kappa_max = 15 / 8 * dpsi / CURVE["transition_m"]                          # peak dψ/dx of the smoothstep
    heading = np.arctan(slope)
    assert np.max(np.abs(np.diff(heading))) / dx <= kappa_max * 1.01          # bounded curvature
    assert np.max(np.abs(np.diff(heading))) / dx > 0.95 * kappa_max
    assert heading[0] == 0.0 and heading[-1] == pytest.approx(dpsi, abs=1e-9)  # net heading change
    assert np.allclose(np.arctan(path.slope(np.array([10.0, 200.0]))), [0.0, dpsi], atol=1e-6)
    assert curve_path().length_m == path.length_m
    with pytest.raises(ValueError, match="heading_change_deg"):
        curve_heading_rad(0.0, 95.0)
    res = simulate(SteeringConfig(manoeuvre="curve"), n_runs=2, seed=1)
    assert not res.diverged.any()


def test_one_registry_of_manoeuvre_names():
    """The config's choices, the CLI's and the path builders all come from ``manoeuvres.MANOEUVRES``."""
    import argparse

    from vvsteer.cli.options import add_config_arguments
    from vvsteer.model.config import OPTIONS
    from vvsteer.model.manoeuvres import MANOEUVRES
    from vvsteer.model.task import slalom_path

    assert OPTIONS["manoeuvre"].choices == MANOEUVRES == ("slalom", "lane_change", "double_lane_change", "curve")
    p = argparse.ArgumentParser()
    add_config_arguments(p)
    for name in MANOEUVRES:
        assert p.parse_args(["--manoeuvre", name]).manoeuvre == name
        assert path_from_config(SteeringConfig(manoeuvre=name)).length_m > 0
    assert path_from_config(SteeringConfig()) == slalom_path(3.0, 62.5, 10)
    lead = path_from_config(SteeringConfig(path_start="lead_in"))
    assert lead.name == "slalom_lead_in" and lead.length_m == 50.0 + 625.0
