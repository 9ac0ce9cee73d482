"""The PNGs of ``twin report`` (:mod:`twin.analysis.run_report`), in edge units.

Each ``*_png(ch, marks, path)`` draws the panels for which the log has channels, on a grid
sharing the time axis, and saves a PNG at ``path`` (which may be a temporary name).
``hydraulics.png`` is the panel set of thesis Fig. 7.34 b-j, lettered as there (the
machine's three cylinders, boom, arm and bucket, are c-e). matplotlib draws off-screen (Agg).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from twin.analysis.run_report import MARGIN_BAND_PA, PumpMarks, RunChannels, loss_groups
from twin.results import MOVING_SPEED_M_S, TimeSeries
from twin.units import BAR, DEG, LPM, MM

#: a panel: title, y label, and what draws it on its axes
Panel = tuple[str, str, Callable[[Any], None]]
KN = 1e3  # N per kN
KJ = 1e3  # J per kJ


def _save(panels: list[Panel], path: Any, title: str, *, columns: int = 3,
          share_time: bool = True) -> None:
    """Lay ``panels`` out ``columns`` wide, label them and save the PNG."""
    columns = min(columns, len(panels))
    rows = math.ceil(len(panels) / columns)
    fig = Figure(figsize=(5.0 * columns, 3.2 * rows), dpi=90, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, columns, squeeze=False, sharex=share_time).ravel()
    for ax, (name, ylabel, draw) in zip(axes, panels, strict=False):
        draw(ax)
        ax.set_title(name, fontsize=10)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize=7)
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    for ax in axes[len(panels) - columns:len(panels)]:
        ax.xaxis.set_tick_params(labelbottom=True)  # above a hidden panel: its ticks too
        if not ax.get_xlabel():  # a panel with its own abscissa (the energy split) keeps it
            ax.set_xlabel("time [s]")
    fig.suptitle(title, fontsize=11)
    fig.savefig(path, format="png")  # the path is a temporary name (.part)


def _lines(series: TimeSeries, fields: dict[str, str], scale: float) -> Callable[[Any], None]:
    """Draw ``field -> label`` of ``series`` divided by ``scale``."""
    def draw(ax: Any) -> None:
        for name, label in fields.items():
            ax.plot(series.time, series[name] / scale, lw=1.0, label=label)
    return draw


def _per_cylinder(ch: RunChannels, name: str, scale: float) -> Callable[[Any], None]:
    def draw(ax: Any) -> None:
        for cyl, s in ch.cylinders.items():
            ax.plot(s.time, s[name] / scale, lw=1.0, label=cyl)
    return draw


# -- hydraulics (Fig. 7.34 b-j) ----------------------------------------------------------

def hydraulics_png(ch: RunChannels, marks: PumpMarks, path: Any) -> None:
    """The thesis's letters stay with their panels when some are missing (a replay without
    cylinders starts at (f)); cylinders past the third have none."""
    panels: list[Panel] = []
    if ch.cylinders:
        panels.append(("(b) actuator forces", "force [kN]", _per_cylinder(ch, "force_n", KN)))
    for i, (cyl, s) in enumerate(ch.cylinders.items()):
        letter = f"({'cde'[i]}) " if i < 3 else ""
        panels.append((f"{letter}pressure in the {cyl} actuator", "pressure [bar]",
                       _lines(s, {"p_a_pa": "head", "p_b_pa": "rod"}, BAR)))
    if ch.pump is not None:
        panels += [(f"({letter}) {name}", y, d)
                   for letter, (name, y, d) in zip("fghij", _pump_panels(ch.pump, marks),
                                                   strict=True)]
    _save(panels, path, "Hydraulics (panels as thesis Fig. 7.34 b-j)")


def _pump_panels(pump: TimeSeries, marks: PumpMarks) -> list[Panel]:
    def dp(ax: Any) -> None:
        lo, hi = (marks.margin_pa - MARGIN_BAND_PA) / BAR, (marks.margin_pa + MARGIN_BAND_PA) / BAR
        ax.axhspan(lo, hi, color="tab:green", alpha=0.2,
                   label=f"margin {marks.margin_pa / BAR:.1f} ± {MARGIN_BAND_PA / BAR:.1f} bar")
        ax.plot(pump.time, (pump["p_s_pa"] - pump["p_ls_pa"]) / BAR, lw=1.0, label="p_s - p_ls")

    def spool(name: str, at_m: float, what: str) -> Callable[[Any], None]:
        def draw(ax: Any) -> None:
            ax.plot(pump.time, pump[name] / MM, lw=1.0, label="spool")
            ax.axhline(at_m / MM, color="tab:red", ls="--", lw=0.9,
                       label=f"{at_m / MM:.2f} mm: {what}")
        return draw

    return [
        ("pressures across the FC", "pressure [bar]",
         _lines(pump, {"p_s_pa": "pump p_s", "p_ls_pa": "LS p_ls"}, BAR)),
        ("differential pressure across the FC", "dp [bar]", dp),
        ("displacement of the FC", "x [mm]",
         spool("x_ls_spool_m", marks.fc_open_m, "path to the control piston")),
        ("displacement of the PC", "x [mm]",
         spool("x_pc_spool_m", marks.pc_open_m, "cut-off opens")),
        ("swash angle", "angle [deg]", _lines(pump, {"swash_rad": "swash"}, DEG)),
    ]


# -- motion, flows -----------------------------------------------------------------------

def motion_png(ch: RunChannels, marks: PumpMarks, path: Any) -> None:
    panels: list[Panel] = []
    if ch.cylinders:
        def speeds(ax: Any) -> None:
            _per_cylinder(ch, "speed_m_s", MM)(ax)
            for sign in (1, -1):
                ax.axhline(sign * MOVING_SPEED_M_S / MM, color="grey", ls=":", lw=0.8)

        panels += [(_lengths_title(ch), "length [mm]", _lengths(ch)),
                   (f"cylinder speeds (dotted: ±{MOVING_SPEED_M_S / MM:g} mm/s, moving)",
                    "speed [mm/s]", speeds)]
    if ch.operator is not None:
        panels.append(("pilot pressures, a - b", "pressure [bar]", _signed_pilots(ch.operator)))
        if "tip_error_m" in ch.operator:
            panels.append(("tip error against the plan (working plane)", "error [mm]",
                           _lines(ch.operator, {"tip_error_m": "tip"}, MM)))
    if ch.valves:
        def spools(ax: Any) -> None:
            for section, s in ch.valves.items():
                ax.plot(s.time, s["x_main_m"] / MM, lw=1.0, label=section)

        panels.append(("main-spool positions", "x [mm]", spools))
    _save(panels, path, "Motion", columns=2)


def _planned(ch: RunChannels) -> dict[str, str]:
    """Cylinder -> its planned length on /operator (a trajectory operator's log)."""
    op = ch.operator
    return {} if op is None else {c: f"l_plan_{c}_m" for c in ch.cylinders
                                  if f"l_plan_{c}_m" in op}


def _lengths_title(ch: RunChannels) -> str:
    return "cylinder lengths (dashed: planned)" if _planned(ch) else "cylinder lengths"


def _lengths(ch: RunChannels) -> Callable[[Any], None]:
    """The cylinder lengths, and a trajectory operator's planned lengths dashed in the
    same colours."""
    planned = _planned(ch)

    def draw(ax: Any) -> None:
        for cyl, s in ch.cylinders.items():
            line, = ax.plot(s.time, s["length_m"] / MM, lw=1.0, label=cyl)
            if cyl in planned:
                op = ch.operator
                ax.plot(op.time, op[planned[cyl]] / MM, lw=0.8, ls="--",
                        color=line.get_color())
    return draw


def _signed_pilots(operator: TimeSeries) -> Callable[[Any], None]:
    sections = [n.removeprefix("p_pilot_").removesuffix("_a_pa") for n in operator
                if n.startswith("p_pilot_") and n.endswith("_a_pa")]

    def draw(ax: Any) -> None:
        for s in sections:
            signed = operator[f"p_pilot_{s}_a_pa"] - operator[f"p_pilot_{s}_b_pa"]
            ax.plot(operator.time, signed / BAR, lw=1.0, label=s)
    return draw


def flows_png(ch: RunChannels, marks: PumpMarks, path: Any) -> None:
    panels: list[Panel] = []
    if ch.pump is not None:
        panels.append(("pump outlet flow", "flow [l/min]",
                       _lines(ch.pump, {"q_out_m3s": "pump"}, LPM)))
    for cyl, s in ch.cylinders.items():
        panels.append((f"{cyl} cylinder flows (into the chamber)", "flow [l/min]",
                       _lines(s, {"q_a_m3s": "head", "q_b_m3s": "rod"}, LPM)))
    _save(panels, path, "Flows", columns=2)


# -- energy, soil ------------------------------------------------------------------------

def energy_png(ch: RunChannels, marks: PumpMarks, path: Any) -> None:
    energy = ch.energy
    assert energy is not None
    groups = loss_groups(energy)
    lines = {"e_shaft_j": "engine (shaft) work"} | {f"e_loss_{g}_j": f"loss: {g}"
                                                    for g in groups}

    def split(ax: Any) -> None:
        work = [("e_shaft_j", "engine", "black"), ("e_cylinders_j", "to cylinders", "tab:blue"),
                ("e_swing_j", "to swing", "tab:cyan"), ("e_soil_j", "on soil", "tab:brown")]
        work = [w for w in work if w[0] in energy]  # e_swing_j: runs with the swing drive
        names = [w[0] for w in work] + [f"e_loss_{g}_j" for g in groups]
        labels = [w[1] for w in work] + list(groups)
        final = [float(energy[n][-1] - energy[n][0]) / KJ if energy.time.size else np.nan
                 for n in names]
        ax.barh(labels, final, color=[w[2] for w in work] + ["tab:red"] * len(groups))
        ax.invert_yaxis()
        ax.set_xlabel("energy over the log [kJ]")

    panels: list[Panel] = [("cumulative energy", "energy [kJ]", _lines(energy, lines, KJ)),
                           ("final split", "", split)]
    _save(panels, path, "Energy", columns=2, share_time=False)


def soil_png(ch: RunChannels, marks: PumpMarks, path: Any) -> None:
    soil = ch.soil
    assert soil is not None

    def force(ax: Any) -> None:
        f = np.stack([soil[n] for n in ("f_x_n", "f_y_n", "f_z_n")])
        ax.plot(soil.time, np.linalg.norm(f, axis=0) / KN, lw=1.2, label="|F|")
        ax.plot(soil.time, soil["f_x_n"] / KN, lw=0.8, label="x")
        ax.plot(soil.time, soil["f_z_n"] / KN, lw=0.8, label="z")

    panels: list[Panel] = [
        ("cutting depth", "depth [mm]", _lines(soil, {"depth_m": "depth"}, MM)),
        ("soil force on the bucket tip", "force [kN]", force),
        ("bucket fill", "volume [m³]", _lines(soil, {"fill_m3": "fill"}, 1.0)),
        ("bucket fill ratio", "fill [%]", _lines(soil, {"fill_ratio": "of heaped"}, 0.01)),
    ]
    _save(panels, path, "Soil", columns=2)
