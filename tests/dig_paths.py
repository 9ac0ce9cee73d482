"""The bundled clay dig's path with its former dump, for tests of what that path showed.

Sessions 1-7 dumped at -80 deg (x 4.8 m, z 2.2 m, 14.5 s), on a tip-space quintic
throughout: the bucket kept 62 % of its load and lowered it back to the trench. The bundled
scenarios now open the bucket to -28 deg so that it empties, and plan the segments from the
curl on in cylinder space; two behaviours are still tested on the former path, where they
occur: the tracking of a tip-space quintic through the lift, and the growing mode of a boom
lowering a loaded bucket through its main spool.
"""

from __future__ import annotations

import tomllib

from twin.resources import bundled_path

DIG = bundled_path("scenarios", "dig-clay-1500rpm.toml")


def former_dump(doc: dict) -> dict:
    """``doc`` (a parsed dig scenario) with the former lift, dump and return, in place."""
    for via in doc["operator"]["via"]:  # the former path was a tip-space quintic throughout
        via.pop("interpolate", None)
    lift, dump, back = doc["operator"]["via"][-3:]
    lift["bucket_angle_deg"] = -180.0
    dump.update(t_s=14.5, x_m=4.8, z_m=2.2, bucket_angle_deg=-80.0)
    back["t_s"] = 17.5
    doc["run"]["duration_s"] = 18.5
    return doc


def former_clay_dig() -> dict:
    """dig-clay-1500rpm.toml with the former dump (a parsed scenario document)."""
    return former_dump(tomllib.loads(DIG.read_text()))
