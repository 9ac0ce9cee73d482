"""What the Rerun recording of a run shows, and how it is laid out.

:func:`plan_series` decides, from the topics of a log alone (no data read), which entity
each plotted channel goes to and which panel shows it: an ``overview`` tab first (pump and
cylinder pressures, flows, main spools, cylinder lengths, soil force), then one tab per
subsystem instance (pump, each valve section, each cylinder, soil, energy, joints,
operator) with one time-series view per unit inside it. Plots are in engineering units
(bar, l/min, mm, deg, rpm, kJ via :func:`twin.results.edge_name`; forces of cylinders and
soil in kN, bucket fill in litres, joint rates in deg/s, see :data:`PLOT_UNIT`).
:func:`build_blueprint` puts the 3D view of the machine, seen from its right side
(:func:`side_eye`), beside those tabs.

Entity paths: ``world/...`` for the 3D scene, ``plots/<topic>/<channel_unit>`` for a
simulated channel (e.g. ``plots/pump/p_s_bar``), ``.../field`` below it for the measured
channel drawn beside it, ``plots/field/<name>`` for measured channels without a simulated
counterpart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fnmatch import fnmatchcase

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from twin.io.reader import TopicInfo
from twin.io.topics import ANCHOR_A, ANCHOR_B, TERRAIN
from twin.results import base_name, edge_name

TIMELINE = "sim_time"
WORLD = "world"
#: fields drawn in 3D only (cylinder anchors)
NOT_PLOTTED = frozenset(ANCHOR_A + ANCHOR_B)
#: order of the subsystem tabs; others follow in log order
TAB_ORDER = ("pump", "valve", "cylinder", "soil", "energy", "joints", "operator")
OVERVIEW_TAB = "overview"

#: (first part of the topic, SI unit) -> plotted unit, where the edge unit of
#: twin.results reads badly: cylinder forces of 10-60 kN, a bucket of ~0.1 m3, joints
#: turning at a few deg/s (fractions of an rpm)
PLOT_UNIT = {("cylinder", "N"): "kN", ("soil", "N"): "kN", ("soil", "m3"): "l",
             ("joints", "rad/s"): "deg/s"}

#: (topic, field prefix) -> a view of its own for those fields, beside the one per unit
#: (the plan on /operator: a tip error of centimetres would be flat beside metres)
VIEW_GROUPS = {("energy", "e_loss_"): "losses", ("operator", "l_plan_"): "planned lengths",
               ("operator", "tip_plan_"): "planned tip", ("operator", "tip_error"): "tip error"}

#: the overview tab: (view title, [(topic pattern, field without its unit suffix)])
OVERVIEW: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = (
    ("pump", (("/pump", "p_s"), ("/pump", "p_ls"))),
    ("cylinders", (("/cylinder/*", "p_a"), ("/cylinder/*", "p_b"))),
    ("flows", (("/pump", "q_out"), ("/cylinder/*", "q_a"))),
    ("main spools", (("/valve/*", "x_main"),)),
    ("cylinder lengths", (("/cylinder/*", "length"),)),
    ("soil force on the bucket", (("/soil", "f_x"), ("/soil", "f_z"))),
)

#: line colours of the overview, by the last part of the topic; a second channel of
#: the same instance in one view (rod side after cap side) is drawn lighter
FAMILY_RGB = {"pump": (230, 70, 70), "boom": (240, 140, 30), "arm": (60, 190, 90),
              "bucket": (80, 140, 240), "swing": (200, 90, 200), "soil": (255, 120, 0)}
_OTHER_RGB = (160, 160, 160)
#: line colours of the other views, in channel order: distinct hues, bright enough on
#: Rerun's dark background
PALETTE = ((66, 165, 245), (255, 167, 38), (102, 187, 106), (239, 83, 80), (171, 120, 230),
           (255, 238, 88), (38, 198, 218), (236, 64, 122), (170, 130, 100), (200, 200, 200))

#: direction from the scene centre to the eye: the machine's right side (-y), a little
#: from the front (+x) and above, so the digging plane x-z is seen almost square on
EYE_DIRECTION = (0.2, -1.0, 0.3)
#: vertical field of view of Rerun's 3D eye (deg). Measured on a headless 0.41 viewer:
#: a 2 m square 10 m in front of the eye spans 175 of the 905 px of the view's height,
#: 2 atan(0.5 * 2 / 10 * 905 / 175) = 54.7 deg
EYE_FOV_Y_DEG = 55.0


@dataclass(frozen=True)
class SeriesChannel:
    """A plotted channel: where it comes from and where it goes."""

    topic: str
    field: str           # field in the log (SI)
    si_unit: str
    label: str           # plotted name with its unit, e.g. "p_s_bar"
    unit: str            # plotted unit, e.g. "bar"
    entity: str          # e.g. "plots/pump/p_s_bar"
    base: str = ""       # field without its unit suffix, e.g. "p_s"

    @property
    def instance(self) -> str:
        """Last part of the topic: ``"/cylinder/boom" -> "boom"``."""
        return self.topic.strip("/").split("/")[-1]

    @property
    def legend(self) -> str:
        """Name in the plot legend, e.g. ``"boom p_a"`` (the unit is in the view title)."""
        return f"{self.instance} {self.base or self.label}"


@dataclass
class SeriesView:
    title: str
    unit: str
    channels: list[SeriesChannel] = field(default_factory=list)
    extra_entities: list[str] = field(default_factory=list)  # measured overlays
    by_instance: bool = False  # lines coloured by instance (FAMILY_RGB)


@dataclass
class SeriesTab:
    name: str
    views: list[SeriesView] = field(default_factory=list)


@dataclass
class SeriesPlan:
    tabs: list[SeriesTab]

    def channels(self) -> list[SeriesChannel]:
        """Every plotted channel once (a channel may be shown in several views)."""
        seen: dict[str, SeriesChannel] = {}
        for tab in self.tabs:
            for view in tab.views:
                for c in view.channels:
                    seen.setdefault(c.entity, c)
        return list(seen.values())

    def views_of(self, entity: str) -> list[SeriesView]:
        """Every view that shows the channel ``entity``."""
        return [v for tab in self.tabs for v in tab.views
                if any(c.entity == entity for c in v.channels)]


def plot_name(topic: str, base: str, si_unit: str) -> tuple[str, str]:
    """Plotted name and unit: ``("/cylinder/boom", "force", "N") -> ("force_kN", "kN")``."""
    unit = PLOT_UNIT.get((topic.strip("/").split("/")[0], si_unit))
    if unit is None:
        return edge_name(base, si_unit)
    return f"{base}_{unit.replace('/', '_')}", unit


def topic_entity(topic: str) -> str:
    return "plots/" + topic.strip("/")


def plan_series(topics: dict[str, TopicInfo]) -> SeriesPlan:
    """Overview tab, then tabs and views for the scalar fields of every topic (terrain
    and anchors excluded)."""
    tabs: list[SeriesTab] = []
    for topic, info in _ordered(topics):
        if topic == TERRAIN:
            continue
        views: dict[str, SeriesView] = {}
        for f in info.fields:
            if f.repeated or f.name in NOT_PLOTTED:
                continue
            base = base_name(f.name, f.unit)
            label, unit = plot_name(topic, base, f.unit)
            group = next((g for (head, prefix), g in VIEW_GROUPS.items()
                          if topic.strip("/") == head and base.startswith(prefix)), "")
            title = f"{topic.strip('/')}{' ' + group if group else ''} [{unit}]"
            view = views.setdefault(f"{unit}/{group}", SeriesView(title, unit))
            view.channels.append(SeriesChannel(topic, f.name, f.unit, label, unit,
                                               f"{topic_entity(topic)}/{label}", base))
        if views:
            tabs.append(SeriesTab(topic.strip("/").replace("/", " "), list(views.values())))
    overview = overview_tab([c for tab in tabs for v in tab.views for c in v.channels])
    return SeriesPlan(([overview] if overview.views else []) + tabs)


def overview_tab(channels: list[SeriesChannel]) -> SeriesTab:
    """The views of :data:`OVERVIEW`, with the channels of the log that match them (a
    view of channels in two units is split, one view per unit)."""
    tab = SeriesTab(OVERVIEW_TAB)
    for title, picks in OVERVIEW:
        by_unit: dict[str, SeriesView] = {}
        for pattern, base in picks:
            for c in channels:
                if c.base == base and fnmatchcase(c.topic, pattern):
                    by_unit.setdefault(c.unit, SeriesView(f"{title} [{c.unit}]", c.unit,
                                                          by_instance=True)).channels.append(c)
        tab.views += list(by_unit.values())
    return tab


def _ordered(topics: dict[str, TopicInfo]) -> list[tuple[str, TopicInfo]]:
    def rank(item: tuple[int, tuple[str, TopicInfo]]) -> tuple[int, int]:
        index, (topic, _) = item
        head = topic.strip("/").split("/")[0]
        return (TAB_ORDER.index(head) if head in TAB_ORDER else len(TAB_ORDER), index)

    return [item for _, item in sorted(enumerate(topics.items()), key=rank)]


def line_colors(view: SeriesView) -> dict[str, tuple[int, int, int]]:
    """Colour of every entity of a view (Rerun's own colours, hashed from the entity
    path, often give two lines of a view nearly the same hue).

    A ``by_instance`` view (overview) gives each channel its instance's family colour
    (:data:`FAMILY_RGB`), mixed with white by 45 % for each earlier channel of the same
    instance in the view; other views take :data:`PALETTE` in order. A measured overlay
    (``<channel>/field``) takes the colour of its channel, other overlays the next
    palette colours."""
    colors: dict[str, tuple[int, int, int]] = {}
    count: dict[str, int] = {}
    for index, c in enumerate(view.channels):
        if not view.by_instance:
            colors[c.entity] = PALETTE[index % len(PALETTE)]
            continue
        n = count.get(c.instance, 0)
        count[c.instance] = n + 1
        rgb = np.array(FAMILY_RGB.get(c.instance, _OTHER_RGB), dtype=float)
        mix = 1.0 - 0.55 ** n
        colors[c.entity] = tuple(int(round(v)) for v in rgb + (255.0 - rgb) * mix)
    for entity in view.extra_entities:
        parent = entity.rsplit("/", 1)[0]
        colors[entity] = colors.get(parent, PALETTE[len(colors) % len(PALETTE)])
    return colors


@dataclass(frozen=True)
class Eye:
    """A 3D eye: where it is and what it looks at (m, world frame)."""

    position: tuple[float, float, float]
    look_target: tuple[float, float, float]


def side_eye(lo: np.ndarray, hi: np.ndarray, aspect: float) -> Eye:
    """Eye on :data:`EYE_DIRECTION` from the centre of the box ``lo``-``hi`` (m, world
    frame), looking at that centre with z up, as close as it can be with all eight
    corners of the box inside a view of width / height ``aspect`` and vertical field of
    view :data:`EYE_FOV_Y_DEG`."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    centre = 0.5 * (lo + hi)
    back = np.asarray(EYE_DIRECTION, dtype=float)
    back /= np.linalg.norm(back)                      # from the centre to the eye
    right = np.cross(-back, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, -back)
    tan_y = math.tan(math.radians(EYE_FOV_Y_DEG) / 2)
    tan_x = tan_y * aspect
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])]) - centre
    # a corner at depth (distance - o.back) in front of the eye is inside the view when
    # |o.right| <= tan_x * depth and |o.up| <= tan_y * depth
    toward = corners @ back
    distance = float(np.max(np.maximum(toward + np.abs(corners @ right) / tan_x,
                                       toward + np.abs(corners @ up) / tan_y)))
    position = centre + back * distance
    return Eye(tuple(float(v) for v in position), tuple(float(v) for v in centre))


def build_blueprint(plan: SeriesPlan, *, has_3d: bool, eye: Eye | None = None,
                    machine_name: str = "machine") -> rrb.Blueprint:
    """3D view of the machine (if any) beside one tab of plots per subsystem, the
    overview tab shown first. ``eye`` places the 3D camera (default: Rerun's own)."""
    tabs = [rrb.Grid(*[_series_view(v) for v in tab.views], name=tab.name)
            for tab in plan.tabs if tab.views]
    tabs.append(rrb.TextDocumentView(origin="run", name="run"))
    plots = rrb.Tabs(*tabs, name="plots", active_tab=0)
    if not has_3d:
        return rrb.Blueprint(plots, collapse_panels=True)
    eye_controls = None if eye is None else rrb.EyeControls3D(
        position=eye.position, look_target=eye.look_target, eye_up=(0.0, 0.0, 1.0))
    machine = rrb.Spatial3DView(
        name=machine_name, origin="/", contents=[f"/{WORLD}/**", "/urdf/**"],
        eye_controls=eye_controls,
        # the URDF loader logs boxes without a fill mode: Rerun would draw wireframes
        defaults=[rr.Boxes3D.from_fields(fill_mode=rr.components.FillMode.Solid)],
        overrides={f"/{WORLD}/soil/{trail}": rrb.VisibleTimeRanges(
            timeline=TIMELINE, start=rrb.TimeRangeBoundary.infinite(),
            end=rrb.TimeRangeBoundary.cursor_relative()) for trail in ("tip_path", "tip_plan")})
    return rrb.Blueprint(rrb.Horizontal(machine, plots, column_shares=[1, 1]),
                         collapse_panels=True)


def _series_view(view: SeriesView) -> rrb.TimeSeriesView:
    contents = [c.entity for c in view.channels] + view.extra_entities
    simulated = {c.entity for c in view.channels}
    overrides = {f"/{entity}": (rr.SeriesLines if entity in simulated else rr.SeriesPoints)
                 .from_fields(colors=[rgb]).visualizer()
                 for entity, rgb in line_colors(view).items()}
    return rrb.TimeSeriesView(name=view.title, origin="/", contents=contents,
                              overrides=overrides)
