"""A Python entry point for notebooks and scripts: run a scenario, get named channels.

What ``twin run`` does, as one call that returns an object instead of printing::

    from twin.api import run

    r = run("scenarios/dig-clay-1500rpm.toml", duration_s=6.0,
            overrides={"engine.speed_rpm": 2000})
    r.summary["fc_dp_mean_bar"]              # the summary of twin run --json (units in keys)
    pump = r.channels("/pump")               # a TimeSeries in SI: pump["p_s_pa"], pump.time
    r.log.to_pandas("/pump")                 # the same as a DataFrame (needs pandas)
    r.linearise().modes()                    # the modes at the end of the run (twin modes)
    r.report("report/")                      # the plots and page of twin report

    from twin.api import bench

    b = bench("pump-standby", t_end_s=3.0, sets=["fc.preload_shift=-0.2 mm"])
    b.scalars["standby_bar"], b.series["p_s"]   # the figures and time series of twin bench

``summary`` holds what ``twin run --json`` prints: plain Python floats, ints and strings,
and None where the JSON has null (a figure the run could not compute, e.g. no samples while
moving), never numpy scalars or NaN (one conversion for both,
:func:`twin.jsonvalues.json_values`).

``overrides`` are scenario fields by their dotted path (as ``twin sweep --set``), validated
like the file itself. The run is logged to ``log`` (an MCAP file, as ``twin run -o``, the
overrides recorded as ``twin run --set`` records them), or to a temporary file that lives as
long as the result does.
"""

from __future__ import annotations

import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from twin.resources import bundled_path

DEFAULT_SCENARIO = "dig-clay-1500rpm.toml"
#: what lets run() replace an existing log (the command line's --force), as messages name it
OVERWRITE = "overwrite=True"


@dataclass
class RunResult:
    """A finished run: its summary, the log read back, and the model and final state (for
    :meth:`linearise` or further study).

    ``summary``: the figures of ``twin run --json``, as plain Python values (float, int,
    str; None where the JSON has null)."""

    summary: dict[str, Any]
    log: Any  # twin.io.reader.RunLog
    model: Any  # twin.cosim.TwinModel
    state: Any  # twin.cosim.TwinState at the end
    _tmp: Any = field(default=None, repr=False)  # keeps a temporary log's folder alive

    @property
    def topics(self) -> list[str]:
        """The log's topics (``/pump``, ``/cylinder/boom``, ...)."""
        return sorted(self.log.topics)

    def report(self, out_dir: str | Path, *, force: bool = False) -> Any:
        """``twin report`` of this run into ``out_dir`` (earlier report files there replaced
        only with ``force``): a :class:`twin.analysis.run_report.RunReport` (its files and
        the figures computed from the log)."""
        from twin.analysis.run_report import write_run_report  # noqa: PLC0415

        return write_run_report(self.log, out_dir, force=force, field="out_dir",
                                switch="force=True")

    def channels(self, topic: str) -> Any:
        """Every field of a topic as a :class:`twin.results.TimeSeries` (SI units)."""
        return self.log.channels(topic)

    def linearise(self) -> Any:
        """The coupled twin linearised at the end of the run
        (:func:`twin.analysis.linear.linearise`)."""
        from twin.analysis.linear import linearise  # noqa: PLC0415

        return linearise(self.model, self.state)


def run(scenario: str | Path | None = None, *, duration_s: float | None = None,
        overrides: Mapping[str, Any] | None = None, log: str | Path | None = None,
        overwrite: bool = False) -> RunResult:
    """Run a scenario file (default: the bundled clay dig cycle) and return its result.

    ``log``: where the MCAP log goes (an existing file only with ``overwrite``); None: a
    temporary file kept while the result lives. TwinInputError (one line) for a bad
    scenario, override, duration or log path, before the run; SimulationDiverged if the run
    diverges (its log is not kept: ``twin run`` keeps it). A KeyboardInterrupt ends the run
    early: the result then has ``summary["status"] == "interrupted"``."""
    from twin.cosim import TwinModel, simulate  # noqa: PLC0415
    from twin.errors import SimulationDiverged  # noqa: PLC0415
    from twin.io.reader import RunLog  # noqa: PLC0415
    from twin.io.sim_log import RunRecorder  # noqa: PLC0415
    from twin.jsonvalues import json_values  # noqa: PLC0415
    from twin.outputs import check_output, written_atomically  # noqa: PLC0415
    from twin.scenario import checked_duration, parse_scenario, scenario_document  # noqa: PLC0415
    from twin.sweep import override_texts, with_values  # noqa: PLC0415

    path = Path(scenario) if scenario is not None else bundled_path("scenarios",
                                                                     DEFAULT_SCENARIO)
    doc = with_values(scenario_document(path), dict(overrides or {}), where="overrides")
    sc = parse_scenario(doc, str(path))
    duration = sc.run.duration_s if duration_s is None else checked_duration(
        duration_s, sc.run.macro_step_ms, field="duration_s")
    tmp = tempfile.TemporaryDirectory(prefix="twin-run-") if log is None else None
    log_path = Path(tmp.name) / "run.mcap" if tmp is not None else Path(log)
    check_output(log_path, field="log", force=overwrite, suffix=".mcap",
                 inputs={"scenario": path}, switch=OVERWRITE)
    model = TwinModel.from_scenario(sc, str(path))
    with written_atomically(log_path, replace=overwrite, switch=OVERWRITE) as part:
        # recorded as twin run --set records them: the log and its scenario reproduce the run
        recorder = RunRecorder(part, model, overrides=override_texts(overrides or {}))
        try:
            state, summary = simulate(model, on_sample=recorder, duration=duration)
        except BaseException as exc:
            recorder.close("failed")
            if isinstance(exc, SimulationDiverged):  # named by its scenario, as twin run does
                raise exc.in_scenario(path) from None
            raise
        recorder.close(summary.status)
    return RunResult(json_values(summary.to_json()), RunLog.open(log_path), model, state, tmp)


def bench(name: str, *, sets: Sequence[str] = (), params_file: str | Path | None = None,
          **flags: Any) -> Any:
    """``twin bench NAME``: one of the thesis rigs with its flags as keywords (``t_end_s=3``),
    ``sets`` as ``--set KEY=VALUE`` (pump or valve parameters) and ``params_file`` as
    ``--params``; returns its :class:`twin.results.RigResult` (``scalars``, ``series``)."""
    from twin.bench.registry import run_rig  # noqa: PLC0415

    return run_rig(name, params_file=None if params_file is None else str(params_file),
                   sets=[sets] if isinstance(sets, str) else list(sets), **flags)
