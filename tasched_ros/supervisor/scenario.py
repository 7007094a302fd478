"""A night's scripted disturbances (``tasched-night --scenario FILE``): what happens, and when.

The file is YAML with one list, ``events``; each event has ``at_s`` -- sim seconds after the
first horizon's start -- and one action::

    events:
      - {at_s: 1800, fault: alma/t1, reason: mount encoder}   # SetTelescopeState FAULT
      - {at_s: 3600, repair: alma/t1}                         # SetTelescopeState IDLE
      - {at_s: 2400, target: {name: GRB261215A, ra_deg: 150.0, dec_deg: -30.0,
                              duration_s: 600, priority: 5}}  # SubmitTarget, window: now on
      - {at_s: 5400, kill: site_cerro_tololo}                 # SIGKILL a process of the night
      - {at_s: 3000, cut: cerro_tololo, for_s: 1800}          # the site's link down (netns)

A killed site process or global scheduler is started again by the supervisor, once
(docs/operations.md, "A process dies"); a ``target`` takes SubmitTarget's fields (its window
runs from the event for ``window_s``, default to the end of the horizon; one telescope unless
``n_telescopes`` says more; repeats with ``n_visits``, ``min_interval_s``, ``max_interval_s``,
the window then usually set with ``window_s``; a region with ``region_healpix_path`` -- a path
the global scheduler's process can open -- or ``region_polygon_ra_deg``/``_dec_deg`` lists,
and ``max_pointings``). The supervisor fires
each event when its clock passes ``at_s`` and writes every outcome -- the service's answer, the
signal sent -- to ``scenario.json`` in the run folder. A bad file is refused before the night
starts, naming the event and the value.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from ..core.errors import InputError
from ..core.inputs import yaml_text

ACTIONS = ("kill", "fault", "repair", "target", "cut")
TARGET_FIELDS = {"name": str, "target_id": str, "ra_deg": float, "dec_deg": float,
                 "duration_s": float, "priority": float, "filter": str, "n_telescopes": int,
                 "n_visits": int, "min_interval_s": float, "max_interval_s": float,
                 "region_healpix_path": str, "max_pointings": int,
                 "region_polygon_ra_deg": lambda v: [float(x) for x in v],
                 "region_polygon_dec_deg": lambda v: [float(x) for x in v]}
EXTRA = {"fault": {"reason"}, "target": {"window_s"}, "cut": {"for_s"}}


@dataclass
class Event:
    """One scripted disturbance and, once fired, what came of it."""

    at_s: float
    action: str
    subject: str  # a process, SITE/TEL, a site, or the target's name
    options: dict[str, object] = field(default_factory=dict)
    fired_wall_s: float | None = None
    outcome: str = ""


def load_scenario(path: Path, *, processes: Collection[str],
                  telescopes: Mapping[str, Collection[str]]) -> list[Event]:
    """The events of ``path`` by time, each checked against the night's processes and sites."""
    source = str(path)
    try:
        doc = yaml_text.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise InputError(f"not a readable scenario: {exc}", source=source) from exc
    if not isinstance(doc, dict) or set(doc) != {"events"} or not isinstance(doc["events"], list):
        raise InputError("expected one key, 'events', holding a list", source=source, value=doc)
    events = [_event(item, f"{source}: event {k + 1}", processes, telescopes)
              for k, item in enumerate(doc["events"])]
    return sorted(events, key=lambda e: e.at_s)


def _event(item: object, source: str, processes: Collection[str],
           telescopes: Mapping[str, Collection[str]]) -> Event:
    if not isinstance(item, dict):
        raise InputError("an event is a mapping with 'at_s' and one action", source=source,
                         value=item)
    at = item.get("at_s")
    if isinstance(at, bool) or not isinstance(at, int | float) or not 0 <= at < 1e7:
        raise InputError(f"at_s={at!r}: sim seconds after the first horizon start, in "
                         "[0, 1e7)", source=source, value=at)
    actions = [a for a in ACTIONS if a in item]
    if len(actions) != 1:
        raise InputError(f"one action of {', '.join(ACTIONS)} per event, got {actions or 'none'}",
                         source=source, value=item)
    action = actions[0]
    unknown = set(item) - {"at_s", action, *EXTRA.get(action, ())}
    if unknown:
        raise InputError(f"unknown key(s) {sorted(unknown)} for a {action!r} event",
                         source=source, value=item)
    options = {k: item[k] for k in EXTRA.get(action, ()) if k in item}
    subject = item[action]
    if action == "kill" and subject not in processes:
        raise InputError(f"kill={subject!r}: not a process of this night; processes: "
                         f"{', '.join(sorted(processes))}", source=source, value=subject)
    if action in ("fault", "repair"):
        site, _, tel = str(subject).partition("/")
        if tel not in telescopes.get(site, ()):
            raise InputError(f"{action}={subject!r}: not a SITE/TEL of this night",
                             source=source, value=subject)
    if action == "cut":
        length = options.get("for_s")
        if subject not in telescopes or not _positive(length):
            raise InputError(f"cut={subject!r}, for_s={length!r}: a site of this night and a "
                             "duration > 0 (sim seconds)", source=source, value=item)
    if action == "target":
        subject, options = _target(subject, options, source)
    return Event(float(at), action, str(subject), options)


def _target(fields: object, options: dict[str, object],
            source: str) -> tuple[str, dict[str, object]]:
    """A target event's SubmitTarget fields, typed (the global scheduler judges the values)."""
    if not isinstance(fields, dict) or "name" not in fields:
        raise InputError("target: a mapping of SubmitTarget fields with at least 'name'",
                         source=source, value=fields)
    unknown = set(fields) - set(TARGET_FIELDS)
    if unknown:
        raise InputError(f"target: unknown field(s) {sorted(unknown)}; fields: "
                         f"{', '.join(TARGET_FIELDS)}", source=source, value=fields)
    try:
        typed = {k: TARGET_FIELDS[k](v) for k, v in fields.items()}
    except (TypeError, ValueError) as exc:
        raise InputError(f"target: {exc}", source=source, value=fields) from exc
    window = options.get("window_s")
    if window is not None and not _positive(window):
        raise InputError(f"window_s={window!r}: sim seconds > 0", source=source, value=window)
    return str(typed["name"]), {**options, "request": {"n_telescopes": 1, **typed}}


def _positive(value: object) -> bool:
    return (not isinstance(value, bool) and isinstance(value, int | float)
            and math.isfinite(value) and 0 < value < 1e7)
