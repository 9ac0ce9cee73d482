"""Reading a URDF into a Pinocchio model, with one-line errors for bad files.

The URDF must be a tree (the bucket linkage is closed by the machine data, not by the
URDF): Pinocchio silently accepts a link with two parent joints and builds a broken model
(NOTES §1), so the tree is checked here first. urdfdom prints its own messages on the C
stderr; they are caught and the first one goes into the :class:`TwinInputError`.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import pinocchio as pin

from twin.errors import TwinInputError
from twin.params import read_input_text

_ONE_DOF = {"revolute", "prismatic"}


@contextlib.contextmanager
def _captured_c_stderr() -> Iterator[list[str]]:
    """Redirect file descriptor 2 (C code writes there) and collect the lines."""
    lines: list[str] = []
    try:
        saved = os.dup(2)
    except OSError:  # no usable fd 2 (embedded interpreter): let the messages through
        yield lines
        return
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines.extend(tmp.read().decode(errors="replace").splitlines())


def _check_tree(root: ET.Element, file: Path) -> dict[str, float]:
    """Links, joints and tree shape; returns the mass of every link (kg)."""
    if root.tag != "robot":
        raise TwinInputError(f"root element is <{root.tag}>", file=file, expected="<robot>")
    masses: dict[str, float] = {}
    for link in root.findall("link"):
        name = link.get("name")
        if not name:
            raise TwinInputError("a <link> has no name", file=file)
        if name in masses:
            raise TwinInputError(f"link {name!r} is defined twice", file=file)
        mass = link.find("inertial/mass")
        try:
            masses[name] = float(mass.get("value", "0")) if mass is not None else 0.0
        except ValueError:
            raise TwinInputError(f"link {name!r}: mass is not a number", file=file) from None
    parent_of: dict[str, str] = {}
    for joint in root.findall("joint"):
        jname, jtype = joint.get("name", "?"), joint.get("type", "")
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            raise TwinInputError(f"joint {jname!r} lacks <parent> or <child>", file=file)
        p, c = parent.get("link", ""), child.get("link", "")
        for end in (p, c):
            if end not in masses:
                raise TwinInputError(f"joint {jname!r} names link {end!r}, which does not "
                                     "exist", file=file)
        if c in parent_of:
            raise TwinInputError(
                f"link {c!r} has two parent joints: a URDF must be a tree", file=file,
                expected="an open tree; declare loop closures in the machine data file")
        if jtype in _ONE_DOF and joint.find("limit") is None:
            raise TwinInputError(f"{jtype} joint {jname!r} has no <limit>", file=file)
        if jtype not in _ONE_DOF | {"fixed"}:
            raise TwinInputError(f"joint {jname!r} is of type {jtype!r}", file=file,
                                 expected="revolute, prismatic or fixed (one coordinate "
                                          "per joint)")
        parent_of[c] = p
    roots = [name for name in masses if name not in parent_of]
    if len(roots) != 1:
        raise TwinInputError(f"{len(roots)} root links ({', '.join(roots[:4])})", file=file,
                             expected="one root link")
    return masses


def load_urdf(path: str | Path) -> tuple[pin.Model, dict[str, float]]:
    """Pinocchio model (base fixed to the world) and link masses of a URDF file."""
    path = Path(path)
    text = read_input_text(path, expected="a URDF file")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise TwinInputError(f"not valid XML ({exc})", file=path) from None
    masses = _check_tree(root, path)
    model, error = None, ""
    with _captured_c_stderr() as messages:
        try:
            model = pin.buildModelFromXML(text)
        except (ValueError, RuntimeError) as exc:
            error = str(exc)
    if model is None:
        detail = next((m.split("Error:", 1)[1].strip() for m in messages if "Error:" in m),
                      error)
        raise TwinInputError(f"not a valid URDF ({detail})", file=path)
    if model.nq != model.nv:
        raise TwinInputError("a joint has more position than velocity coordinates", file=path,
                             expected="revolute or prismatic joints only")
    if not model.check(model.createData()):
        raise TwinInputError("Pinocchio's model check failed", file=path)
    return model, masses
