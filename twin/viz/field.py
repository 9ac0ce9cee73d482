"""Measured channels drawn beside the simulated ones (``twin view --field FIELD``).

The field log (CSV or MCAP) is read by :func:`twin.io.field.read_field_log`: SI channels
under canonical names (``p_pump``, ``swash``...). The canonical channel table says where
each one lives in a run log (``p_pump`` -> ``/pump/p_s_pa``); such a channel is drawn as
points in the view of that simulated channel (``plots/pump/p_s_bar/field``). Channels
without a counterpart in the run get views of their own in a ``field`` tab. Samples the
import flagged (clipped) or that have no value are left out.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr

from twin import units
from twin.io.field import FieldLog, channel_table, check_time_range, read_field_log
from twin.results import edge_name
from twin.viz.blueprint import SeriesPlan, SeriesTab, SeriesView
from twin.viz.recording import sim_time

FIELD_TAB = "field"


def load_field(path: str | Path) -> FieldLog:
    """The measured log of ``twin view --field``, its times within what the recording's
    nanosecond time line holds (1e300 s gave null time stamps and two warnings)."""
    log = read_field_log(path)
    check_time_range(log)
    return log


@dataclass(frozen=True)
class FieldOverlay:
    """A measured channel and where it is drawn."""

    entity: str
    time_s: np.ndarray
    values_si: np.ndarray
    si_unit: str
    unit: str
    name: str
    beside: bool  # drawn in a simulated channel's view


def match_field(plan: SeriesPlan, field: FieldLog) -> list[FieldOverlay]:
    """Place the measured channels: matched ones join their simulated channel's view, the
    others go to a ``field`` tab added to ``plan``. Data are logged by :func:`log_field`."""
    sim = {(c.topic, c.field): c for c in plan.channels()}
    table = channel_table()
    overlays = []
    unmatched: dict[str, SeriesView] = {}
    for name in field.names:
        t, values = field.signal(name)
        si_unit = field.unit(name)
        info = table.get(name)
        channel = sim.get((info.run_topic, info.run_field)) if info and info.run else None
        if channel is not None:
            entity = f"{channel.entity}/field"
            overlays.append(FieldOverlay(entity, t, values, si_unit, channel.unit,
                                         f"{channel.label} (field: {name})", True))
            for view in plan.views_of(channel.entity):  # its tab and the overview
                view.extra_entities.append(entity)
            continue
        label, unit = edge_name(name, si_unit)
        entity = f"plots/{FIELD_TAB}/{label}"
        overlays.append(FieldOverlay(entity, t, values, si_unit, unit, label, False))
        view = unmatched.setdefault(unit, SeriesView(f"{FIELD_TAB} [{unit}]", unit))
        view.extra_entities.append(entity)
    if unmatched:
        plan.tabs.append(SeriesTab(FIELD_TAB, list(unmatched.values())))
    return overlays


def log_field(rec: rr.RecordingStream, overlays: list[FieldOverlay]) -> None:
    """Measured channels as points, in the unit of the view they are drawn in."""
    for o in overlays:
        shown = o.values_si if o.unit == o.si_unit else \
            units.from_si(units.to_si(o.values_si, o.si_unit), o.unit)
        rec.log(o.entity, rr.SeriesPoints(names=o.name, marker_sizes=2.0), static=True)
        rec.send_columns(o.entity, indexes=sim_time(o.time_s),
                         columns=rr.Scalars.columns(scalars=np.asarray(shown, dtype=float)))
