"""The report of ONE run: the plots an engineer looks at after a run, and figures from its log.

``write_run_report(log, out_dir)`` writes ``out_dir/index.html`` and the PNGs of
:mod:`twin.analysis.run_plots` (hydraulics as thesis Fig. 7.34 b-j, motion, flows, energy,
and soil when the bucket touched it). Every figure on the page is computed from the log's
channels (:func:`figures`), never taken from the run summary, so a replay or a log from
another machine is reported the same way. A log that lacks some topics (a replay, a log
cut short) is drawn from what it has and the page names what is missing; one with none of
the topics is refused. Values are SI here; the plots and the page show edge units.

The marks on the plots come from the run's pump parameter set (the ``.toml`` attachment of
the log that is a pump parameter file, else the packaged ``mvp60.toml``):
- margin: the flow compensator's crack-open margin, :func:`crack_margin` (17.0 bar; the
  ``fc.preload_shift`` of mvp60.toml is set for it, thesis §6.4.1 / §7.5.1 "about 17 bar");
- FC opening: ``-fc.meter_underlap``, where the FC's P -> I edge opens its path to the
  control piston (3.87 mm, Table 7.1; §7.5.1 rounds it to 3.90 mm);
- PC opening: ``-pc.meter_underlap``, the cut-off's P -> control edge (2.08 mm, Table 2.2;
  §7.5.1: 2.10 mm).
The band around the margin is ±:data:`MARGIN_BAND_PA`; samples count as moving by the run
summary's rule, :func:`twin.results.machine_moving`: a cylinder faster than
:data:`~twin.results.MOVING_SPEED_M_S`, or in a run with the swing drive the swing faster
than :data:`~twin.results.MOVING_SWING_RAD_S`.
"""

from __future__ import annotations

import html
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twin.analysis.report_folder import INDEX, fmt_figure, write_report_files
from twin.errors import TwinInputError
from twin.io import topics as tp
from twin.io.reader import RunLog
from twin.results import MOVING_SPEED_M_S, MOVING_SWING_RAD_S, TimeSeries, machine_moving
from twin.units import BAR, MM

#: Pa: half-width of the band around the pump margin counted as "at the margin" (the
#: tolerance of the Table 7.10 check, tests/cosim/test_table_7_10.py: 17 ± 3 bar)
MARGIN_BAND_PA = 3.0 * BAR


def _remedy(switch: str) -> str:
    """What an output folder holding a report already is told to do; ``switch`` is what
    replaces its files (``--force``; in the Python API ``force=True``)."""
    return f"an empty or new directory, or {switch} to replace its files"


#: what ``-o DIR`` holding a report already is told to do
REMEDY = _remedy("--force")
#: the topics a report draws, as the page names them when missing
EXPECTED_TOPICS = (tp.PUMP, f"{tp.CYLINDER_PREFIX}*", f"{tp.VALVE_PREFIX}*", tp.OPERATOR,
                   tp.ENERGY, tp.SOIL)
#: metadata of the log shown on the page (key -> label)
METADATA_SHOWN = {"scenario": "scenario", "overrides": "overrides", "created_utc": "created",
                  "git_revision": "git revision", "solver": "solver",
                  "log_rate_hz": "log rate (Hz)", "kind": "kind", "twin_version": "twin version",
                  "replay.field_source": "replayed field log", "replay.mode": "replay mode"}


@dataclass(frozen=True)
class PumpMarks:
    """The pump settings the plots mark (SI), and where they were read."""

    margin_pa: float
    fc_open_m: float
    pc_open_m: float
    source: str

    def to_json(self) -> dict[str, Any]:
        return {"margin_bar": self.margin_pa / BAR, "margin_band_bar": MARGIN_BAND_PA / BAR,
                "fc_open_mm": self.fc_open_m / MM, "pc_open_mm": self.pc_open_m / MM,
                "moving_speed_mm_s": MOVING_SPEED_M_S / MM,
                "moving_swing_rad_s": MOVING_SWING_RAD_S, "pump_parameters": self.source}


@dataclass
class RunChannels:
    """The topics of a run log the report draws (SI); None or empty where the log has none."""

    pump: TimeSeries | None
    cylinders: dict[str, TimeSeries]
    valves: dict[str, TimeSeries]
    operator: TimeSeries | None
    energy: TimeSeries | None
    soil: TimeSeries | None
    missing: list[str] = field(default_factory=list)
    #: the swing joint's rate (``rate_rad_s``) in a run with the swing drive, else None
    #: (without its drive the run summary does not count the swing either)
    swing: TimeSeries | None = None

    @property
    def touched_soil(self) -> bool:
        return self.soil is not None and bool(np.nanmax(self.soil["depth_m"], initial=0.0) > 0)


@dataclass
class RunReport:
    """What a report wrote and computed: its files (index last), figures and settings."""

    index: Path
    files: list[Path]
    figures: dict[str, float | int | None]
    marks: PumpMarks
    missing: list[str]

    def to_json(self) -> dict[str, Any]:
        return {"report": str(self.index), "files": [str(f) for f in self.files],
                "figures": self.figures, "settings": self.marks.to_json(),
                "missing_topics": self.missing}


# -- reading -----------------------------------------------------------------------------

def read_channels(log: RunLog) -> RunChannels:
    """The report's topics of ``log``, read in one pass; TwinInputError if it has none."""
    names = [t for t in log.topics if _drawn(t)]
    if not names:
        raise TwinInputError(_no_topics_problem(log), file=log.path,
                             expected="a log written by twin run or twin replay, with "
                                      f"{', '.join(EXPECTED_TOPICS)}")
    swing_driven = tp.SWING_DRIVE in log.topics and tp.JOINTS in log.topics
    loaded = log.load([*names, tp.JOINTS] if swing_driven else names)
    series = {t: loaded[t] for t in names}  # the log's order (boom, arm, bucket), not a set's
    cylinders = {t.removeprefix(tp.CYLINDER_PREFIX): s for t, s in series.items()
                 if t.startswith(tp.CYLINDER_PREFIX)}
    valves = {t.removeprefix(tp.VALVE_PREFIX): s for t, s in series.items()
              if t.startswith(tp.VALVE_PREFIX)}
    found = {tp.PUMP: tp.PUMP in series, f"{tp.CYLINDER_PREFIX}*": bool(cylinders),
             f"{tp.VALVE_PREFIX}*": bool(valves), tp.OPERATOR: tp.OPERATOR in series,
             tp.ENERGY: tp.ENERGY in series, tp.SOIL: tp.SOIL in series}
    return RunChannels(series.get(tp.PUMP), cylinders, valves, series.get(tp.OPERATOR),
                       series.get(tp.ENERGY), series.get(tp.SOIL),
                       missing=[t for t, ok in found.items() if not ok],
                       swing=_swing_rate(loaded[tp.JOINTS], log) if swing_driven else None)


def _swing_rate(joints: TimeSeries, log: RunLog) -> TimeSeries | None:
    """The swing joint's rate from ``/joints`` (None if the log has no rate of it)."""
    name = f"qd_{_swing_joint(log)}_rad_s"
    if name not in joints:
        return None
    out = TimeSeries(joints.time)
    out.add("rate_rad_s", joints[name], "rad/s")
    return out


def _swing_joint(log: RunLog) -> str:
    """The swing joint's name: ``frames.swing_joint`` of the attached machine file, else
    the bundled machine's "swing"."""
    machine = log.machine_attachment
    if machine is None:
        return "swing"
    try:
        text = tomllib.loads(machine.data.decode())["frames"]["swing_joint"]["text"]
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, KeyError, TypeError):
        return "swing"
    return text if isinstance(text, str) else "swing"


def _drawn(topic: str) -> bool:
    return topic in (tp.PUMP, tp.OPERATOR, tp.ENERGY, tp.SOIL) or (
        topic.startswith((tp.CYLINDER_PREFIX, tp.VALVE_PREFIX)))


def _no_topics_problem(log: RunLog) -> str:
    from twin.io.field import FIELD_TOPIC_PREFIX

    if any(t.startswith(FIELD_TOPIC_PREFIX) for t in log.topics):
        return ("a field log (twin import) has no twin topics to report; compare it with a "
                "run (twin compare) or drive the twin with it (twin replay)")
    return "the log has none of the topics a report draws"


def pump_marks(log: RunLog) -> PumpMarks:
    """The margin and spool openings of the run's pump parameter set (module docstring)."""
    from twin.hydraulics.compensators import crack_margin
    from twin.hydraulics.pump import PumpParams, load_pump

    params, source = _attached_pump(log)
    if params is None:
        params, source = load_pump(), "twin/data/mvp60.toml (the log attaches no pump file)"
    changed = _run_pump_overrides(log)
    if changed:
        params = PumpParams.from_paramset(params.source.with_values(changed))
        source += f", with the run's pump_overrides ({', '.join(sorted(changed))})"
    return PumpMarks(margin_pa=crack_margin(params.fc), fc_open_m=-params.fc.meter_underlap,
                     pc_open_m=-params.pc.meter_underlap, source=source)


def _run_pump_overrides(log: RunLog) -> dict[str, tuple[Any, str]]:
    """The pump values the run changed (its ``parameter_overrides.json``), in SI; none for a
    log without them or whose record cannot be read."""
    from twin.hydraulics.pump import PUMP_SCHEMA
    from twin.params import parse_overrides

    entries = tp.recorded_overrides(log.attachments, "pump")
    try:
        return parse_overrides(entries, PUMP_SCHEMA, file=tp.PARAMETER_OVERRIDES,
                               field="pump")
    except TwinInputError:
        return {}  # not this version's record: the attached file's values are shown


def _attached_pump(log: RunLog) -> tuple[Any, str]:
    """The first ``.toml`` attachment that is a valid pump parameter file, and its name."""
    from twin.hydraulics.pump import PUMP_SCHEMA, PumpParams

    ps, name = _attached_params(log, PUMP_SCHEMA)
    return (None, "") if ps is None else (PumpParams.from_paramset(ps),
                                          f"{name} attached to the log")


def _attached_params(log: RunLog, schema: Any) -> tuple[Any, str]:
    """The first ``.toml`` attachment that is a valid parameter file of ``schema`` (its
    ParamSet), and its name; (None, "") without one."""
    from twin.params import parse_params

    for name, attachment in log.attachments.items():
        if not name.endswith(".toml"):
            continue
        try:
            text = attachment.data.decode()
            return parse_params(tomllib.loads(text), schema, file=name, text=text), name
        except (UnicodeDecodeError, tomllib.TOMLDecodeError, TwinInputError):
            continue  # another parameter file (scenario, valve, oil ...)
    return None, ""


def fuel_litres(log: RunLog, e_fuel_kj: float | None) -> float | None:
    """The fuel (l) of ``e_fuel_kj`` by the heating value and density of the engine file
    the log attaches; None without either."""
    from twin.prime_mover import SCHEMA, fuel_params

    if e_fuel_kj is None:
        return None
    ps, _ = _attached_params(log, SCHEMA)
    return None if ps is None else fuel_params(ps).litres(e_fuel_kj * 1e3)


# -- figures -----------------------------------------------------------------------------

def moving_mask(ch: RunChannels, time_s: np.ndarray) -> np.ndarray | None:
    """Samples (on ``time_s``) where the machine moves, by the run summary's rule
    (:func:`twin.results.machine_moving`: a cylinder, or the swing where driven); None
    without cylinders. Channels logged on other times are interpolated onto ``time_s``."""
    if not ch.cylinders:
        return None
    speeds = [_on(time_s, s, "speed_m_s") for s in ch.cylinders.values()]
    swing = None if ch.swing is None else _on(time_s, ch.swing, "rate_rad_s")
    return np.asarray(machine_moving(speeds, swing), dtype=bool)


def _on(time_s: np.ndarray, series: TimeSeries, name: str) -> np.ndarray:
    """Channel ``name`` of ``series`` on the times ``time_s``."""
    if series.time.shape == time_s.shape and np.array_equal(series.time, time_s):
        return series[name]
    return np.interp(time_s, series.time, series[name])


def margin_figures(dp_pa: np.ndarray, moving: np.ndarray, margin_pa: float,
                   band_pa: float = MARGIN_BAND_PA) -> dict[str, float | int | None]:
    """Mean FC dp over the moving samples, and the percentage of them within
    ``margin_pa`` ± ``band_pa`` (edges included); None where no sample moves."""
    sel = moving & np.isfinite(dp_pa)
    n = int(sel.sum())
    if n == 0:
        return {"fc_dp_mean_moving_bar": None, "fc_dp_in_band_pct": None, "moving_samples": 0}
    inside = np.abs(dp_pa[sel] - margin_pa) <= band_pa
    return {"fc_dp_mean_moving_bar": float(np.mean(dp_pa[sel])) / BAR,
            "fc_dp_in_band_pct": 100.0 * float(np.mean(inside)), "moving_samples": n}


def figures(ch: RunChannels, marks: PumpMarks) -> dict[str, float | int | None]:
    """The figures table, from the channels (edge units in the keys)."""
    out: dict[str, float | int | None] = {"duration_s": _duration(ch)}
    for name, s in ch.cylinders.items():
        out[f"peak_p_{name}_head_bar"] = _peak_bar(s["p_a_pa"])
        out[f"peak_p_{name}_rod_bar"] = _peak_bar(s["p_b_pa"])
    if ch.pump is not None:
        out["peak_p_pump_bar"] = _peak_bar(ch.pump["p_s_pa"])
        moving = moving_mask(ch, ch.pump.time)
        if moving is None:  # no cylinder speeds (a hydraulics replay): n/a, keys kept
            moving = np.zeros(ch.pump.time.size, dtype=bool)
        dp = ch.pump["p_s_pa"] - ch.pump["p_ls_pa"]
        out |= margin_figures(dp, moving, marks.margin_pa)
    if ch.energy is not None:
        out |= _energy_figures(ch.energy)
    if ch.soil is not None and ch.soil.time.size:
        out["fill_final_m3"] = float(ch.soil["fill_m3"][-1])
        out["fill_max_m3"] = float(np.nanmax(ch.soil["fill_m3"]))  # the run summary's fill
        out["fill_final_pct"] = 100.0 * float(ch.soil["fill_ratio"][-1])
        if "dumped_kg" in ch.soil:  # logs from before it was logged have none
            dumped = ch.soil["dumped_kg"]
            out["dumped_kg"] = float(dumped[-1] - dumped[0])  # over the log, as the energies
    if ch.operator is not None:
        out |= tip_error_figures(ch.operator)
    return out


def tip_error_figures(operator: TimeSeries) -> dict[str, float]:
    """RMS and largest tip error against a tip-space plan (m), over every logged sample of
    ``/operator`` ``tip_error_m`` (the run summary takes every 10th step: they agree to
    well under a millimetre at 1 kHz); none for a log without it (valve tables, joint- or
    cylinder-space plans, logs from before it was logged)."""
    if "tip_error_m" not in operator:
        return {}
    error = operator["tip_error_m"]
    error = error[np.isfinite(error)]
    if not error.size:
        return {}
    return {"tip_error_rms_m": float(np.sqrt(np.mean(error * error))),
            "tip_error_max_m": float(error.max())}


def loss_groups(energy: TimeSeries) -> list[str]:
    """The loss groups of ``/energy`` (fields ``e_loss_<group>_j``), in log order."""
    return [n.removeprefix("e_loss_").removesuffix("_j") for n in energy
            if n.startswith("e_loss_")]


def _energy_figures(energy: TimeSeries) -> dict[str, float | None]:
    """Energy over the log (last minus first sample of each accumulator), kJ."""
    def over_log(name: str) -> float | None:
        values = energy[name]
        return float(values[-1] - values[0]) / 1e3 if values.size else None

    out = {"e_engine_kj": over_log("e_shaft_j"), "e_cylinders_kj": over_log("e_cylinders_j"),
           "e_soil_kj": over_log("e_soil_j")}
    if "e_swing_j" in energy:  # runs with the swing drive
        out["e_swing_kj"] = over_log("e_swing_j")
    if "e_fuel_j" in energy:  # logs from before the fuel was logged have none
        out["e_fuel_kj"] = over_log("e_fuel_j")
    losses = {f"e_loss_{g}_kj": over_log(f"e_loss_{g}_j") for g in loss_groups(energy)}
    known = [v for v in losses.values() if v is not None]
    return out | losses | {"e_losses_kj": sum(known) if known else None}


def _peak_bar(values_pa: np.ndarray) -> float | None:
    finite = values_pa[np.isfinite(values_pa)]
    return float(finite.max()) / BAR if finite.size else None


def _duration(ch: RunChannels) -> float | None:
    times = [s.time for s in _all_series(ch) if s.time.size]
    if not times:
        return None
    return float(max(t[-1] for t in times) - min(t[0] for t in times))


def _all_series(ch: RunChannels) -> list[TimeSeries]:
    single = [ch.pump, ch.operator, ch.energy, ch.soil]
    return [s for s in single if s is not None] + [*ch.cylinders.values(), *ch.valves.values()]


# -- writing -----------------------------------------------------------------------------

#: every PNG a report can draw (:func:`planned_files` picks those the log has data for)
REPORT_PNGS = frozenset({"hydraulics.png", "motion.png", "flows.png", "energy.png",
                         "soil.png"})


def planned_files(ch: RunChannels) -> dict[str, Callable[..., None]]:
    """PNG name -> its drawing function ``draw(ch, marks, path)``, for what the log has."""
    from twin.analysis import run_plots as rp

    files: dict[str, Callable[..., None]] = {}
    if ch.pump is not None or ch.cylinders:
        files["hydraulics.png"] = rp.hydraulics_png
    if ch.cylinders or ch.operator is not None or ch.valves:
        files["motion.png"] = rp.motion_png
    if ch.pump is not None or ch.cylinders:
        files["flows.png"] = rp.flows_png
    if ch.energy is not None:
        files["energy.png"] = rp.energy_png
    if ch.touched_soil:
        files["soil.png"] = rp.soil_png
    return files


def write_run_report(log: RunLog, out_dir: str | Path, *, force: bool = False,
                     field: str = "-o", switch: str = "--force") -> RunReport:
    """Read ``log``, draw its PNGs and write the page into ``out_dir``, all or nothing
    (:func:`twin.analysis.report_folder.write_report_files`); ``force`` replaces files of
    an earlier report there, and ``switch`` is how the refusal names it."""
    out = Path(out_dir)
    ch = read_channels(log)
    marks = pump_marks(log)
    figs = figures(ch, marks)
    if "e_fuel_kj" in figs:
        figs["fuel_l"] = fuel_litres(log, figs["e_fuel_kj"])
    drawers = planned_files(ch)

    def png(draw: Callable[..., None]) -> Callable[[Path], None]:
        return lambda part: draw(ch, marks, part)

    def page(part: Path) -> None:
        part.write_text(page_html(log, figs, marks, ch.missing, list(drawers)),
                        encoding="utf-8")

    writers: dict[str, Callable[[Path], object]] = {n: png(d) for n, d in drawers.items()}
    writers[INDEX] = page
    files = write_report_files(out, writers, field=field, force=force,
                               expected=_remedy(switch))
    if force:  # an earlier report's plot this log has none of would sit beside the new page
        for name in sorted(REPORT_PNGS - set(drawers)):
            (out / name).unlink(missing_ok=True)
    return RunReport(files[-1], files, figs, marks, ch.missing)


def page_html(log: RunLog, figs: dict[str, float | int | None], marks: PumpMarks,
              missing: list[str], pngs: list[str]) -> str:
    """The report's HTML page: metadata, figures, settings, what is missing, the plots."""
    esc = html.escape
    shown = {"overrides": "none"} | log.metadata  # the --set ones: written only with --set
    meta = "".join(f"<tr><th>{esc(label)}</th><td>{esc(shown[key])}</td></tr>"
                   for key, label in METADATA_SHOWN.items() if key in shown)
    record = log.attachments.get(tp.PARAMETER_OVERRIDES)
    if record is not None:  # the scenario's own overrides, beside the --set ones above
        text = record.data.decode(errors="replace")
        meta += f"<tr><th>parameter overrides</th><td><pre>{esc(text)}</pre></td></tr>"
    status = (log.run_end or {}).get("status", "recovered" if log.recovered else "unknown")
    meta += f"<tr><th>status</th><td>{esc(status)}</td></tr>"
    table = "".join(f"<tr><th>{esc(k)}</th><td>{fmt_figure(v)}</td></tr>" for k, v in figs.items())
    settings = "".join(f"<tr><th>{esc(k)}</th><td>{esc(fmt_figure(v))}</td></tr>"
                       for k, v in marks.to_json().items())
    absent = "".join(f"<li><code>{esc(t)}</code></li>" for t in missing)
    plots = "".join(f'<h3>{esc(Path(p).stem)}</h3><img src="{esc(p)}" alt="{esc(p)}">'
                    for p in pngs)
    band = f"{marks.margin_pa / BAR:.1f} ± {MARGIN_BAND_PA / BAR:.1f} bar"
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>twin report: {esc(log.path.name)}</title>
<style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse}}
td,th{{border:1px solid #ccc;padding:3px 8px;text-align:left;font-size:90%}}
img{{max-width:100%}}</style></head><body>
<h1>Run report: <code>{esc(str(log.path))}</code></h1>
<h2>Log</h2><table>{meta}</table>
<h2>Figures (from the log's channels)</h2>
<p>"moving": a cylinder faster than {MOVING_SPEED_M_S / MM:g} mm/s, or the swing (with its
drive) faster than {MOVING_SWING_RAD_S:g} rad/s; the band is {band}
(pump margin from {esc(marks.source)}). Energies are over the log (last minus first
sample).</p><table>{table}</table>
<h2>Settings marked on the plots</h2><table>{settings}</table>
{f'<h2>Missing topics (not drawn)</h2><ul>{absent}</ul>' if absent else ''}
<h2>Plots</h2>{plots}
</body></html>
"""
