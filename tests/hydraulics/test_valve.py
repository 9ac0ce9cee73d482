"""DPX 100 section: parameters, numpy == CasADi, Jacobians, and single-point physics.

Exact code tests plus checks against the thesis numbers of Tables 3.1-3.3.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from twin.errors import TwinInputError
from twin.fluid import load_oil
from twin.hydraulics import valve as v

OIL = load_oil()
VP = v.load_dpx100()
BAR, MM = 1e5, 1e-3

STATE_KEYS = ("x_spool", "x_comp", "p_int", "p_bridge")
BC_KEYS = ("p_in", "p_ls", "p_tank", "p_a", "p_b")

# points spanning the regimes: dominant section, dependent (throttling), check closed by a
# port above the inlet, spool to B, spool centred
POINTS = [
    ((5.0e-3, 3.85e-3, 101e5, 100e5), (118e5, 99e5, 0.0, 99.5e5, 0.0), 16e5),
    ((4.0e-3, 2.20e-3, 151e5, 60e5), (168e5, 150e5, 0.0, 59e5, 0.0), 12e5),
    ((6.6e-3, 0.01e-3, 150e5, 250e5), (152e5, 149e5, 0.0, 250e5, 0.0), 20e5),
    ((-3.0e-3, 3.0e-3, 80e5, 79e5), (95e5, 78e5, 0.0, 2e5, 78e5), -10e5),
    ((0.0, 0.5e-3, 20e5, 5e5), (17e5, 0.5e5, 0.0, 120e5, 3e5), 0.0),
]


def section_vector(args):
    """All section outputs as one flat list (rates, flows, losses, internals)."""
    s, bc, pilot = args[:4], args[4:9], args[9]
    r = v.section_flows(v.SectionState(*s), v.SectionBoundary(*bc), pilot, VP, OIL)
    vals = [r.dx_spool, r.dx_comp, r.q_int, r.q_bridge, r.q_from_inlet, r.q_to_ls, r.q_to_a,
            r.q_to_b, r.q_to_tank]
    vals += list(r.losses.values()) + list(r.internals.values())
    return vals


def test_spring_rate_from_coil_formula():
    # Table 3.2: 5 active coils, 16 mm mean diameter, 2.91 mm wire; G = 79 GPa (assumed)
    k = 79e9 * (2.91e-3) ** 4 / (8 * (16e-3) ** 3 * 5)
    assert VP.spring_rate == pytest.approx(k, rel=1e-12)
    assert VP.spring_rate == pytest.approx(34.58e3, rel=1e-3)  # N/m
    # pilot pistons of 14 mm (Table 3.2 el. 7-8): full 6.6 mm stroke at 14.8 bar
    assert VP.pilot_area == pytest.approx(math.pi * 0.014**2 / 4)
    assert VP.spool_full_stroke_pilot / BAR == pytest.approx(14.82, abs=0.01)


def test_compensator_orifices_in_series():
    a05, a1 = math.pi * 0.5e-3**2 / 4, math.pi * 1e-3**2 / 4  # Table 3.3 el. 14 and 24
    assert VP.comp_orifice_area == pytest.approx(1 / math.sqrt(1 / a05**2 + 1 / a1**2))


@pytest.mark.parametrize("point", POINTS)
def test_section_numpy_equals_casadi_and_jacobian_matches_fd(point):
    s, bc, pilot = point
    args = [*s, *bc, pilot]
    num = np.array([float(x) for x in section_vector(args)])
    sym = ca.SX.sym("a", len(args))
    expr = ca.vertcat(*section_vector(list(ca.vertsplit(sym))))
    f = ca.Function("f", [sym], [expr, ca.jacobian(expr, sym)])
    val, jac = f(args)
    val = np.array(val).ravel()
    scale = np.maximum(np.abs(num), 1e-12)
    assert np.all(np.abs(val - num) <= 1e-9 * scale + 1e-15)
    jac = np.array(jac)
    # small steps: orifices are laminar only within a few Pa of zero pressure drop
    steps = np.array([1e-9, 1e-9, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01])
    for j, h in enumerate(steps):
        hi, lo = list(args), list(args)
        hi[j] += h
        lo[j] -= h
        fd = (np.array([float(x) for x in section_vector(hi)])
              - np.array([float(x) for x in section_vector(lo)])) / (2 * h)
        tol = 1e-4 * np.maximum(np.abs(fd), np.abs(jac[:, j])) + 1e-6 * np.max(
            np.abs(jac[:, j])) + 1e-14
        assert np.all(np.abs(jac[:, j] - fd) <= tol), f"column {j}"


def test_section_conserves_volume():
    # every flow the section exchanges is accounted for: inlet + ports + tank + LS + stores
    for s, bc, pilot in POINTS:
        r = v.section_flows(v.SectionState(*s), v.SectionBoundary(*bc), pilot, VP, OIL)
        net = r.q_from_inlet - r.q_to_ls - r.q_to_a - r.q_to_b - r.q_to_tank
        assert net == pytest.approx(float(r.q_int + r.q_bridge), rel=1e-9, abs=1e-15)


def test_piston_check_pushes_only_when_bridge_exceeds_ls():
    base = v.SectionState(5e-3, 3.85e-3, 100e5, 90e5)
    dep = v.section_flows(base, v.SectionBoundary(117e5, 150e5, 0.0, 90e5, 0.0), 16e5, VP, OIL)
    peak = v.section_flows(v.SectionState(5e-3, 3.85e-3, 150e5, 250e5),
                           v.SectionBoundary(152e5, 149e5, 0.0, 250e5, 0.0), 16e5, VP, OIL)
    assert dep.internals["f_piston"] < 1.0  # N: LS above the bridge, piston home
    # 250 bar bridge vs 149 bar LS on the 14 mm piston
    assert peak.internals["f_piston"] == pytest.approx(VP.piston_area * 101e5, rel=1e-3)
    assert peak.dx_comp < 0  # the group closes


def test_spool_leakage_from_data_sheet():
    # Table 3.1: A/B -> T max 9 cm3/min at 100 bar: spool centred, port A at 100 bar
    s = v.SectionState(0.0, 0.0, 0.0, 0.0)
    r = v.section_flows(s, v.SectionBoundary(0.0, 0.0, 0.0, 100e5, 0.0), 0.0, VP, OIL)
    assert -r.q_to_a * 60e6 == pytest.approx(9.0, rel=0.01)  # cm3/min


def test_bad_parameter_files_are_refused(tmp_path):
    text = v.data_path("dpx100.toml").read_text()
    cases = {
        "negative volume": (text.replace('intermediate = { value = 9,', 'intermediate = '
                                         '{ value = -9,'), "chambers.intermediate", "> 0"),
        "non-monotone table": (text.replace("y = [0.0, 0.0, 0.517, 1.413", "y = [0.0, 0.0, "
                                            "0.517, 0.413"), "meter_in.area.y", "decreases"),
        "unknown key": (text.replace("[chambers]", "[chambers]\nbridgee = { value = 1, unit "
                                     '= "cm3", source = "x" }'), "chambers.bridgee",
                        "unknown key"),
        "missing unit": (text.replace('bridge = { value = 17, unit = "cm3",',
                                      "bridge = { value = 17,"), "chambers.bridge.unit",
                         "missing unit"),
    }
    for name, (bad, field, words) in cases.items():
        path = tmp_path / f"{name.replace(' ', '_')}.toml"
        path.write_text(bad)
        with pytest.raises(TwinInputError) as err:
            v.load_dpx100(path)
        msg = err.value.one_line()
        assert str(path) in msg and field in msg and words in msg, (name, msg)
        assert "\n" not in msg


def test_check_seating_volume_from_the_area_table():
    # (A_c / a_o) * trapezoid of the Fig. 3.23 table over the full 0-3.85 mm stroke
    x = np.array([0.0, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 3.85]) * MM
    a = np.array([0.0, 0.0, 1.5, 4.0, 8.0, 30.0, 62.0, 85.0]) * MM**2
    expected = VP.comp_area / VP.comp_orifice_area * np.trapezoid(a, x)
    assert v.check_seating_volume(VP, 3.85 * MM) == pytest.approx(expected, rel=0.01)
    assert v.check_seating_volume(VP, 0.9 * MM) == 0.0  # notches still overlapped
