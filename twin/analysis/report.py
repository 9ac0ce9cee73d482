"""Comparison report: one HTML page and one PNG per channel (measured vs twin, and error).

``write_report(comparison, out_dir)`` writes ``out_dir/index.html`` and
``out_dir/<channel>.png``; values are shown in edge units (bar, l/min, deg, r/min, mm).
Only those files are written (the folder is created if needed); nothing else in it is
touched, and a folder that already holds one of them is refused: an earlier report is
never replaced. A report that fails half-way is removed with the folders it created
(:mod:`twin.analysis.report_folder`, shared with ``twin report``).
matplotlib draws off-screen (Agg canvas, no pyplot state).
"""

from __future__ import annotations

import html
import json
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from twin import units
from twin.analysis.compare import LAG_SIGN, NRMSE_NORMALISATION, Comparison
from twin.analysis.report_folder import INDEX, check_report_dir, fmt_figure, write_report_files
from twin.results import edge_name

__all__ = ["INDEX", "channel_png", "check_report_dir", "write_report"]


def _edge(values: np.ndarray, si_unit: str) -> tuple[np.ndarray, str]:
    unit = edge_name("x", si_unit)[1]
    if unit == si_unit or not units.is_unit(unit):
        return values, unit
    return units.from_si(values, unit), unit


def _error_edge(values: np.ndarray, si_unit: str) -> np.ndarray:
    unit = edge_name("x", si_unit)[1]
    if unit == si_unit or not units.is_unit(unit):
        return values
    return values / (units.to_si(1.0, unit) - units.to_si(0.0, unit))


def channel_png(comparison: Comparison, name: str, path: Path, *, measured_label: str,
                twin_label: str) -> Path:
    """Two panels sharing time: measured and twin; twin - measured. Masked points blank."""
    m, s, mask = comparison.aligned[name]
    unit_si = comparison.channels[name].unit
    grid = comparison.grid
    m_edge, unit = _edge(np.where(mask, m, np.nan), unit_si)
    s_edge, _ = _edge(np.where(mask, s, np.nan), unit_si)
    err = _error_edge(np.where(mask, s - m, np.nan), unit_si)
    fig = Figure(figsize=(9.0, 5.0), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=[2, 1])
    top.plot(grid, m_edge, color="black", lw=1.2, label=measured_label)
    top.plot(grid, s_edge, color="tab:orange", lw=1.0, label=twin_label)
    top.set_ylabel(f"{name} [{unit}]")
    top.legend(loc="best", fontsize=8)
    top.grid(True, alpha=0.3)
    bottom.plot(grid, err, color="tab:red", lw=0.9)
    bottom.axhline(0.0, color="grey", lw=0.6)
    bottom.set_ylabel(f"error [{unit}]")
    bottom.set_xlabel("time [s] (measured clock)")
    bottom.grid(True, alpha=0.3)
    figs = comparison.channels[name].to_json()
    rmse_key = edge_name("rmse", unit_si)[0]
    fig.suptitle(f"{name}: RMSE {fmt_figure(figs.get(rmse_key))} {unit}, "
                 f"NRMSE {fmt_figure(figs['nrmse_pct'])} %, R² {fmt_figure(figs['r2'])}",
                 fontsize=10)
    fig.savefig(path, format="png")  # path may be a temporary name (.part)
    return path


def write_report(comparison: Comparison, out_dir: str | Path, *, measured_label: str,
                 twin_label: str, import_lines: Sequence[str] = ()) -> Path:
    """Write the PNGs and the HTML page, all or none
    (:func:`twin.analysis.report_folder.write_report_files`); returns the path of
    ``index.html``."""
    out = Path(out_dir)
    names = {name: f"{name}.png" for name in comparison.channels}

    def png_writer(name: str) -> Callable[[Path], Path]:
        return lambda part: channel_png(comparison, name, part, measured_label=measured_label,
                                        twin_label=twin_label)

    def page(part: Path) -> None:
        pngs = [out / png for png in names.values()]
        text = _page(comparison, pngs, measured_label, twin_label, import_lines)
        part.write_text(text, encoding="utf-8")

    writers: dict[str, Callable[[Path], object]] = {
        png: png_writer(name) for name, png in names.items()}
    writers[INDEX] = page
    return write_report_files(out, writers)[-1]


def _page(comparison: Comparison, pngs: Sequence[Path], measured_label: str,
          twin_label: str, import_lines: Sequence[str]) -> str:
    data = comparison.to_json()
    esc = html.escape
    columns = ("n", "rmse", "nrmse_pct", "max_error", "bias", "r2", "lag_ms", "measured_range")
    titles = ("n", "RMSE", "NRMSE %", "max |error|", "bias", "R²", "lag ms", "measured range")
    rows = ["<tr><th>channel [unit]</th>" + "".join(f"<th>{t}</th>" for t in titles) + "</tr>"]
    for name, figs in data["channels"].items():
        si = comparison.channels[name].unit
        keys = [k if k in figs else edge_name(k, si)[0] for k in columns]
        cells = "".join(f"<td>{fmt_figure(figs[k])}</td>" for k in keys)
        rows.append(f"<tr><th>{esc(name)} [{esc(figs['unit'])}]</th>{cells}</tr>")
    cycle = "".join(
        f"<tr><th>{esc(k)}</th><td>{fmt_figure(v['measured'])}</td><td>{fmt_figure(v['twin'])}</td>"
        f"<td>{fmt_figure(v['error'])}</td><td>{fmt_figure(v['error_pct'])}</td></tr>"
        for k, v in data["cycle"].items())
    if cycle:
        cycle = ("<tr><th>figure</th><th>measured</th><th>twin</th><th>error</th>"
                 "<th>error %</th></tr>" + cycle)
    skipped = "".join(f"<li>{esc(k)}: {esc(v)}</li>" for k, v in data["skipped"].items())
    notes = "".join(f"<li>{esc(n)}</li>" for n in data["notes"])
    imports = "".join(f"<li>{esc(line)}</li>" for line in import_lines)
    plots = "".join(f'<h3>{esc(p.stem)}</h3><img src="{esc(p.name)}" alt="{esc(p.stem)}">'
                    for p in pngs)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>twin compare: {esc(measured_label)} vs {esc(twin_label)}</title>
<style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse}}
td,th{{border:1px solid #ccc;padding:3px 8px;text-align:left;font-size:90%}}
img{{max-width:100%}}</style></head><body>
<h1>Measured vs twin</h1>
<p>measured: <code>{esc(measured_label)}</code><br>twin: <code>{esc(twin_label)}</code></p>
<p>time offset applied to the twin: {fmt_figure(data['offset_ms'])} ms
({'estimated by cross-correlation' if data['offset_estimated'] else 'given or none'},
search window ±{fmt_figure(data['offset_search_window_ms'])} ms); {esc(LAG_SIGN)}.<br>
grid step {fmt_figure(data['grid_dt_ms'])} ms over t = {fmt_figure(data['window_s'][0])} ..
{fmt_figure(data['window_s'][1])} s. NRMSE normalisation: {esc(NRMSE_NORMALISATION)}.</p>
<h2>Per channel</h2><table>{''.join(rows)}</table>
<h2>Cycle figures</h2><table>{cycle or '<tr><td>none (channels missing)</td></tr>'}</table>
{f'<h2>Not compared</h2><ul>{skipped}</ul>' if skipped else ''}
{f'<h2>Notes</h2><ul>{notes}</ul>' if notes else ''}
{f'<h2>Import report of the measured log</h2><ul>{imports}</ul>' if imports else ''}
<h2>Plots</h2>{plots}
<h2>Figures (JSON)</h2><pre>{esc(json.dumps(data, indent=1))}</pre>
</body></html>
"""
