"""ParaView collections (``.pvd``) of VTU files, written by both models and the studies.

One writer for every series (a FEM branch, the states of a sweep): the ``timestep`` of each
entry is the physical parameter the user gives, so ParaView's time slider shows it.
"""
from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np


def write_pvd(path: str | os.PathLike,
              entries: Iterable[tuple[float, str | os.PathLike] | Mapping[str, Any]]) -> Path:
    """Write a ParaView collection (``.pvd``) of VTU files, e.g. the states of a sweep.

    Parameters
    ----------
    path : path-like
        The ``.pvd`` file.
    entries : iterable of (time, file) pairs or dicts with keys ``file``, ``time`` and
        optionally ``part`` (int) and ``name`` (str)
        ``time`` is the value ParaView's time slider shows (e.g. C_b of each state of a
        sweep). A relative file name is taken as relative to the directory of ``path``
        (ParaView's convention) and written unchanged; an absolute one is stored
        relative to that directory when it lies below it, so the collection can be moved
        together with its files.

    Returns
    -------
    Path
        The written file.
    """
    path = Path(path)
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    coll = ET.SubElement(root, "Collection")
    base = path.parent.resolve()
    for entry in entries:
        if isinstance(entry, Mapping):
            time, file = entry["time"], entry["file"]
            part, name = entry.get("part", 0), entry.get("name")
        else:
            time, file = entry
            part, name = 0, None
        t = float(time)
        if not np.isfinite(t):
            raise ValueError(f"time of {file} must be finite, got {time!r}")
        fp = Path(file)
        try:
            rel = fp.resolve().relative_to(base) if fp.is_absolute() else fp
        except ValueError:
            rel = fp.resolve()
        attrs = {"timestep": repr(t), "group": "", "part": str(int(part)), "file": rel.as_posix()}
        if name is not None:
            attrs["name"] = str(name)
        ET.SubElement(coll, "DataSet", attrs)
    ET.indent(root)
    path.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
    return path
