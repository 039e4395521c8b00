"""VTU/PVD input and output of discrete shells (a thin adapter over meshio).

Output contract: ``initial.vtu`` and ``final.vtu`` are triangle meshes with the beads
in mesh order and the mesh's own (outward oriented) triangles, so a file can be read
back as a restart of the same :class:`~discrete.mesh.ShellMesh`. Standard fields
(:func:`shell_fields`):

point data
    ``height`` (sigma): z of every bead above the substrate plane z = 0;
    ``adhesion_energy`` (eps): the wall energy of every bead;
    ``bead_bending_energy`` (eps): a third of the bending energy of each adjacent triangle;
    ``bead_stretching_energy`` (eps, only when C_s is given): half of each adjacent bond.
cell data
    ``bending_energy`` (eps): half of the energy C_b (1 - n_a . n_b) of each of the
    triangle's three hinges.

Each of the per-bead and per-triangle energies sums to the corresponding total (E_b, W,
E_s), so a plot of them shows where the energy sits without double counting.

meshio's VTU writer drops ``field_data``; :func:`write_shell_vtu` therefore adds a VTK
``<FieldData>`` block itself (which meshio, ParaView and VTK all read back) for numeric
run parameters and, optionally, a JSON string of metadata.
"""
from __future__ import annotations

import contextlib
import io
import json
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from adhesion_common.errors import ParameterError
from adhesion_common.pvd import write_pvd
from adhesion_common.potential import wall_energy_per_bead
from discrete.energy import hinge_bending_energies
from discrete.mesh import ShellMesh

__all__ = [
    "shell_fields",
    "write_shell_vtu",
    "read_shell_vtu",
    "read_field_data",
    "load_restart",
    "write_pvd",
]

#: name of the FieldData array that carries the JSON metadata (UTF-8 bytes as UInt8)
METADATA_ARRAY = "metadata_json"


# ---------------------------------------------------------------- fields
def per_face_bending_energy(x: np.ndarray, mesh: ShellMesh, Cb: float) -> np.ndarray:
    """Bending energy of every triangle (2N-4,), eps.

    Every hinge energy C_b (1 - n_a . n_b) is split equally between its two triangles,
    so the sum over triangles equals E_b.
    """
    e_h = hinge_bending_energies(x, mesh.faces, mesh.hinges, Cb)
    half = 0.5 * e_h
    return (np.bincount(mesh.hinges[:, 0], weights=half, minlength=mesh.n_faces)
            + np.bincount(mesh.hinges[:, 1], weights=half, minlength=mesh.n_faces))


def shell_fields(x: np.ndarray, mesh: ShellMesh, Cb: float,
                 Cs: float | None = None) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Standard point and cell fields of a configuration.

    Parameters
    ----------
    x : (N, 3) float array
        Bead positions (sigma), in mesh order.
    mesh : ShellMesh
        The shell (faces, hinges, bonds and natural lengths).
    Cb : float
        Bending constant C_b (eps).
    Cs : float, optional
        Stretching constant C_s (eps); when given, ``bead_stretching_energy`` is added.

    Returns
    -------
    point_data : dict of (N,) arrays
        ``height`` (sigma), ``adhesion_energy`` (eps), ``bead_bending_energy`` (eps),
        and ``bead_stretching_energy`` (eps) if ``Cs`` is given.
    cell_data : dict of (2N-4,) arrays
        ``bending_energy`` (eps) per triangle.
    """
    x = _check_positions(x, mesh.N)
    face_e = per_face_bending_energy(x, mesh, Cb)
    # a third of each triangle to each of its corners: again sums to E_b
    bead_b = np.bincount(mesh.faces.ravel(), weights=np.repeat(face_e / 3.0, 3), minlength=mesh.N)
    z = x[:, 2].copy()
    point_data: dict[str, np.ndarray] = {
        "height": z,
        "adhesion_energy": np.asarray(wall_energy_per_bead(z), dtype=float),
        "bead_bending_energy": bead_b,
    }
    if Cs is not None:
        L = np.linalg.norm(x[mesh.edges[:, 1]] - x[mesh.edges[:, 0]], axis=1)
        e_bond = 0.5 * Cs * ((L - mesh.rest_lengths) / mesh.rest_lengths) ** 2
        point_data["bead_stretching_energy"] = (
            np.bincount(mesh.edges[:, 0], weights=0.5 * e_bond, minlength=mesh.N)
            + np.bincount(mesh.edges[:, 1], weights=0.5 * e_bond, minlength=mesh.N))
    return point_data, {"bending_energy": face_e}


def _check_positions(x: np.ndarray, n: int | None = None) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3 or (n is not None and x.shape[0] != n):
        want = f"({n}, 3)" if n is not None else "(N, 3)"
        raise ValueError(f"positions must have shape {want}, got {x.shape}")
    return x


# ---------------------------------------------------------------- writing
def write_shell_vtu(path: str | os.PathLike, mesh_or_faces: ShellMesh | np.ndarray, x: np.ndarray,
                    point_data: Mapping[str, np.ndarray] | None = None,
                    cell_data: Mapping[str, np.ndarray] | None = None,
                    field_data: Mapping[str, Any] | None = None,
                    metadata: Mapping[str, Any] | None = None) -> Path:
    """Write a triangulated shell as a VTU file (zlib-compressed binary, via meshio).

    Parameters
    ----------
    path : path-like
        Output file, normally ``*.vtu``. Written to a temporary file first and renamed, so
        an interrupted run never leaves a truncated file behind.
    mesh_or_faces : ShellMesh or (F, 3) int array
        Triangles; the points are written in the given order, unchanged.
    x : (N, 3) float array
        Bead positions (sigma).
    point_data : dict of (N,) or (N, c) arrays, optional
    cell_data : dict of (F,) or (F, c) arrays, optional
    field_data : dict of numbers or 1-D numeric arrays, optional
        Run parameters (e.g. ``N``, ``L0``, ``Cs``, ``Cb``), stored as VTK FieldData.
        When a :class:`ShellMesh` is given, ``N``, ``k`` and ``L0`` are added unless present.
    metadata : dict, optional
        Anything JSON-serialisable (protocol, init path, ...), stored as a JSON string in
        the FieldData array ``metadata_json``; read it back with :func:`read_field_data`.

    Returns
    -------
    Path
        The written file.
    """
    import meshio

    path = Path(path)
    faces = mesh_or_faces.faces if isinstance(mesh_or_faces, ShellMesh) else mesh_or_faces
    faces = np.asarray(faces, dtype=np.int64)
    x = _check_positions(x)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must have shape (F, 3), got {faces.shape}")
    if faces.size and (faces.min() < 0 or faces.max() >= len(x)):
        raise ValueError(f"faces index beads outside 0..{len(x) - 1}")
    pd = {k: _sized(k, v, len(x), "point") for k, v in (point_data or {}).items()}
    cd = {k: [_sized(k, v, len(faces), "cell")] for k, v in (cell_data or {}).items()}

    fd: dict[str, np.ndarray] = {}
    if isinstance(mesh_or_faces, ShellMesh):
        fd.update(N=np.array([mesh_or_faces.N]), k=np.array([mesh_or_faces.k]),
                  L0=np.array([mesh_or_faces.L0]))
    for key, val in (field_data or {}).items():
        arr = np.atleast_1d(np.asarray(val))
        if arr.ndim != 1 or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
            raise ValueError(f"field_data[{key!r}] must be a number or a 1-D numeric array")
        fd[key] = arr.astype(np.int64) if arr.dtype == bool else arr
    if metadata is not None:
        fd[METADATA_ARRAY] = np.frombuffer(json.dumps(dict(metadata), default=str).encode(), dtype=np.uint8)

    m = meshio.Mesh(points=x, cells=[("triangle", faces)], point_data=pd, cell_data=cd)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    meshio.write(tmp, m, file_format="vtu")
    if fd:
        _insert_field_data(tmp, fd)
    os.replace(tmp, path)
    return path


def _sized(name: str, v: Any, n: int, kind: str) -> np.ndarray:
    a = np.asarray(v)
    if a.shape[:1] != (n,):
        raise ValueError(f"{kind} data {name!r} has {a.shape[:1] or 'no'} entries, expected {n}")
    return a


_VTK_TYPES = {np.dtype(np.float64): "Float64", np.dtype(np.float32): "Float32",
              np.dtype(np.int64): "Int64", np.dtype(np.int32): "Int32", np.dtype(np.uint8): "UInt8"}


def _insert_field_data(path: Path, fd: Mapping[str, np.ndarray]) -> None:
    """Add a ``<FieldData>`` block (ASCII arrays) right after ``<UnstructuredGrid>``."""
    parts = []
    for name, arr in fd.items():
        if arr.dtype not in _VTK_TYPES:
            arr = arr.astype(np.float64 if np.issubdtype(arr.dtype, np.floating) else np.int64)
        # repr keeps every digit of a float64, so parameters round-trip exactly
        text = " ".join(repr(float(v)) if arr.dtype.kind == "f" else str(int(v)) for v in arr)
        parts.append(f'<DataArray type="{_VTK_TYPES[arr.dtype]}" Name="{_xml_attr(name)}" '
                     f'NumberOfTuples="{len(arr)}" format="ascii">\n{text}\n</DataArray>')
    block = "<FieldData>\n" + "\n".join(parts) + "\n</FieldData>\n"
    text = path.read_text()
    new, n = re.subn(r"(<UnstructuredGrid[^>]*>\n?)", lambda mo: mo.group(1) + block, text, count=1)
    if n != 1:  # pragma: no cover - meshio always writes this element
        raise RuntimeError(f"unexpected VTU layout in {path}")
    path.write_text(new)


def _xml_attr(s: str) -> str:
    return (str(s).replace("&", "&amp;").replace('"', "&quot;")
            .replace("<", "&lt;").replace(">", "&gt;"))


# ---------------------------------------------------------------- reading
def _read_meshio(path: str | os.PathLike, what: str):
    import meshio

    p = Path(path)
    if not p.is_file():
        raise ParameterError(f"{what} not found: {p}")
    # meshio prints its complaints and then calls sys.exit(1) on a file it cannot parse;
    # catch both, so that the caller gets one ParameterError and the terminal stays clean
    chatter = io.StringIO()
    try:
        with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):
            return meshio.read(p, file_format="vtu")
    except (Exception, SystemExit) as exc:  # ReadError, ParseError, KeyError, SystemExit, ...
        detail = str(exc) if not isinstance(exc, SystemExit) else chatter.getvalue()
        detail = " ".join(detail.split())[:200] or type(exc).__name__
        raise ParameterError(f"{what} {p} is not a readable VTU file ({detail})") from None


def read_shell_vtu(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray],
                                                     dict[str, np.ndarray]]:
    """Read a triangle-mesh VTU file.

    Returns
    -------
    points : (N, 3) float array
        Bead positions (sigma), in file order.
    faces : (F, 3) int64 array
        Triangles, in file order and with the file's vertex order.
    point_data : dict of (N, ...) arrays
    cell_data : dict of (F, ...) arrays

    Raises
    ------
    ParameterError
        If the file is missing, unreadable, or holds anything but one block of triangles.
    """
    m = _read_meshio(path, "VTU file")
    return _unpack(m, path)


def _unpack(m, path) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray]]:
    types = [c.type for c in m.cells]
    if types != ["triangle"]:
        raise ParameterError(f"{path} must hold exactly one block of triangles, found cell blocks {types}")
    points = np.asarray(m.points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ParameterError(f"{path} has points of shape {points.shape}, expected (N, 3)")
    faces = np.asarray(m.cells[0].data, dtype=np.int64)
    point_data = {k: np.asarray(v) for k, v in m.point_data.items()}
    cell_data = {k: np.asarray(v[0]) for k, v in m.cell_data.items()}
    return points, faces, point_data, cell_data


def read_field_data(path: str | os.PathLike) -> dict[str, Any]:
    """FieldData of a VTU file written by :func:`write_shell_vtu`.

    One-element arrays come back as Python scalars; ``metadata_json`` is decoded into the
    dict ``"metadata"``.
    """
    m = _read_meshio(path, "VTU file")
    out: dict[str, Any] = {}
    for key, val in m.field_data.items():
        arr = np.asarray(val)
        if key == METADATA_ARRAY:
            out["metadata"] = json.loads(arr.astype(np.uint8).tobytes().decode())
        elif arr.size == 1:
            out[key] = arr.ravel()[0].item()
        else:
            out[key] = arr
    return out


def load_restart(path: str | os.PathLike, mesh: ShellMesh) -> np.ndarray:
    """Bead positions of a previous ``final.vtu`` (or ``initial.vtu``), checked against ``mesh``.

    The file must hold the same number of points as ``mesh`` and exactly the same
    triangles in the same order (so bead i of the file is bead i of the mesh, and the
    natural lengths and hinges of ``mesh`` apply to it). Positions must be finite and
    above the substrate (z > 0), where the wall energy is finite.

    Parameters
    ----------
    path : path-like
        The VTU file.
    mesh : ShellMesh
        The mesh of the new run.

    Returns
    -------
    x : (N, 3) float array
        Positions (sigma), a fresh writable copy.

    Raises
    ------
    ParameterError
        Missing file ("init file not found: ..."), unreadable file, other point number,
        other connectivity, other recorded L0, non-finite positions, beads at z <= 0.
    """
    m = _read_meshio(path, "init file")
    points, faces, _, _ = _unpack(m, path)
    if len(points) != mesh.N:
        raise ParameterError(f"restart file {path} has {len(points)} points but N = {mesh.N}")
    if faces.shape != mesh.faces.shape:
        raise ParameterError(f"restart file {path} has {len(faces)} triangles but the N = {mesh.N} mesh "
                             f"has {mesh.n_faces}: connectivity differs")
    if not np.array_equal(faces, mesh.faces):
        bad = int(np.count_nonzero(np.any(faces != mesh.faces, axis=1)))
        raise ParameterError(f"restart file {path}: connectivity differs from the N = {mesh.N} geodesic mesh "
                             f"({bad} of {len(faces)} triangles differ); it was not written from this mesh")
    L0 = m.field_data.get("L0")
    if L0 is not None and not np.isclose(float(np.ravel(L0)[0]), mesh.L0, rtol=1e-9, atol=0.0):
        raise ParameterError(f"restart file {path} was written with L0 = {float(np.ravel(L0)[0]):g} "
                             f"but this run has L0 = {mesh.L0:g}")
    if not np.all(np.isfinite(points)):
        raise ParameterError(f"restart file {path} has non-finite positions")
    zmin = float(points[:, 2].min())
    if zmin <= 0.0:
        raise ParameterError(f"restart file {path} has beads at z <= 0 (lowest z = {zmin:g} sigma), "
                             f"inside the substrate where the wall energy is infinite")
    return np.array(points, dtype=float)
