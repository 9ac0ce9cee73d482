"""/operator logs a trajectory operator's plan after the commands: the planned cylinder
lengths (and swing angle), and for a tip-space plan the planned tip and the tip error of
the run summary; a valve table's /operator keeps its commands alone."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from twin.cosim import TwinModel, simulate, tip_plan_of
from twin.io import topics
from twin.io.reader import RunLog
from twin.io.sim_log import RunRecorder
from twin.resources import bundled_path
from twin.scenario import load_scenario

DIG = bundled_path("scenarios", "dig-clay-1500rpm.toml")
SWING_DIG = bundled_path("scenarios", "dig-swing-dump-clay-1500rpm.toml")
TABLE_7_10 = bundled_path("scenarios", "table-7-10-duty-cycle.toml")
TIP_FIELDS = ["tip_plan_x_m", "tip_plan_z_m", "tip_error_m"]


def _model(path: Path) -> TwinModel:
    return TwinModel.from_scenario(load_scenario(path), str(path), compile=False)


def _record(model: TwinModel, log: Path, duration: float) -> tuple[list[float], Any]:
    """A short run logged by the recorder: the sample times it saw and the summary."""
    recorder = RunRecorder(log, model)
    times: list[float] = []

    def on_sample(s: Any) -> None:
        times.append(s.t)
        recorder(s)

    _, summary = simulate(model, on_sample=on_sample, duration=duration)
    recorder.close()
    return times, summary


@pytest.fixture(scope="module")
def dig_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[TwinModel, Path, list, Any]:
    """0.3 s of the clay dig (tip-space plan): its model, log, sample times, summary."""
    model = _model(DIG)
    log = tmp_path_factory.mktemp("dig") / "dig.mcap"
    times, summary = _record(model, log, 0.3)
    return model, log, times, summary


def test_the_plan_follows_the_commands_on_operator(dig_run) -> None:
    model, log, _, _ = dig_run
    names = list(RunLog.open(log).channels(topics.OPERATOR))
    commands = topics.operator_topic(model.sections).names  # what a log had before
    assert names[:len(commands)] == list(commands)
    assert names[len(commands):] == ["l_plan_boom_m", "l_plan_arm_m", "l_plan_bucket_m",
                                     *TIP_FIELDS]


def test_the_logged_lengths_and_tip_are_the_plan_at_the_sample_times(dig_run) -> None:
    model, log, times, _ = dig_run
    ch = RunLog.open(log).channels(topics.OPERATOR)
    assert np.allclose(ch.time, times, rtol=0, atol=1e-9)  # the log's times: ns
    lengths = np.array([model.operator.plan(t)[0] for t in times])
    logged = np.column_stack([ch[f"l_plan_{c}_m"] for c in ("boom", "arm", "bucket")])
    assert np.array_equal(logged, lengths)
    tips = np.array([tip_plan_of(model.operator).tip_reference(t)[:2] for t in times])
    assert np.array_equal(np.column_stack([ch["tip_plan_x_m"], ch["tip_plan_z_m"]]), tips)


def test_the_logged_tip_error_is_the_summarys(dig_run) -> None:
    """The summary squares and averages the tip error every 10th step (100 Hz, from the
    10th): the log's tip_error_m at those samples gives its RMS and its maximum exactly."""
    model, log, times, summary = dig_run
    errors = RunLog.open(log).channels(topics.OPERATOR)["tip_error_m"]
    at_100_hz = errors[10::10]  # sample 0 is the initial state, before the first step
    assert len(at_100_hz) == 30
    sq = 0.0
    for e in at_100_hz.tolist():
        sq += e * e
    assert math.sqrt(sq / len(at_100_hz)) == summary.figures["tip_error_rms_m"]
    assert float(np.max(at_100_hz)) == summary.figures["tip_error_max_m"]
    assert 0.0 < errors.max() < 0.05  # m: the tip follows its plan within centimetres


def test_the_swing_drive_plan_logs_the_planned_swing(tmp_path: Path) -> None:
    model = _model(SWING_DIG)
    times, _ = _record(model, tmp_path / "swing.mcap", 0.02)
    ch = RunLog.open(tmp_path / "swing.mcap").channels(topics.OPERATOR)
    names = list(ch)
    at = names.index("l_plan_boom_m")
    assert names[at:at + 7] == ["l_plan_boom_m", "l_plan_arm_m", "l_plan_bucket_m",
                                "swing_plan_rad", *TIP_FIELDS]
    planned = np.array([model.operator.plan(t)[0] for t in times])
    assert np.array_equal(ch["swing_plan_rad"], planned[:, 3])
    assert np.array_equal(ch["l_plan_bucket_m"], planned[:, 2])


def test_a_valve_table_logs_its_commands_alone(tmp_path: Path) -> None:
    model = _model(TABLE_7_10)
    _record(model, tmp_path / "table.mcap", 0.01)
    names = list(RunLog.open(tmp_path / "table.mcap").channels(topics.OPERATOR))
    assert names == list(topics.operator_topic(model.sections).names)


@pytest.mark.parametrize("path", [DIG, SWING_DIG], ids=["dig", "swing"])
def test_the_float_evaluation_of_the_plan_is_the_plans_to_the_bit(path: Path) -> None:
    """The recorder's planned tip and swing (Python floats, position alone) are
    tip_reference's and swing_at's, in every segment, at its ends and beyond them."""
    model = _model(path)
    plan, tip_plan = model.operator.plan, tip_plan_of(model.operator)
    t0, t1 = tip_plan.t0, tip_plan.t1
    times = [t0 - 1.0, t0, *np.linspace(t0, t1, 997).tolist(), t1, t1 + 1.0,
             *tip_plan.tip.times.tolist()]
    for t in times:
        assert tip_plan.tip_xz(t) == tip_plan.tip_reference(t)[:2].tolist(), t
    if path == SWING_DIG:
        for t in times:
            assert plan.swing.position(min(max(t, t0), t1), 1) == [plan.swing_at(t)[0]], t


def test_the_tip_error_is_measured_in_the_turned_working_plane(tmp_path: Path) -> None:
    """The recorder takes the tip's reach from its own frame pass (the swing axis and the
    plane's forward horizontal read through views of its placements): at a swing of 40 deg
    and at 0 after it, what Machine.tip_pose gives, to the bit."""
    from twin.cosim import initial_state, plane_tip_error

    model = _model(SWING_DIG)
    recorder = RunRecorder(tmp_path / "turned.mcap", model)
    s = initial_state(model)
    tip_plan = tip_plan_of(model.operator)
    for swing_deg in (40.0, 0.0):
        s.mech = model.machine.state_from_cylinders(model.operator.plan(0.5)[0][:3],
                                                    math.radians(swing_deg))
        s.t += 0.001
        recorder(s)
        pose = model.machine.tip_pose(s.mech.q)
        planned = tip_plan.tip_reference(s.t)
        assert pose.reach > 3.0 and abs(pose.position[1]) == pytest.approx(
            pose.reach * math.sin(math.radians(swing_deg)))
        assert recorder._plan_view[-1] == plane_tip_error(pose.reach, float(pose.position[2]),
                                                          planned) > 0.0
    recorder.close()
