"""VTK export of one run: shapes, theory shapes, head and transient, for ParaView.

Every shape is one VTK XML unstructured grid (``.vtu``, written by meshio's
VTU writer, binary with zlib compression) whose cells are the ``N - 1`` line
segments of the centreline. The files of one export (``directory/``)::

    reference.vtu           the stress-free discrete helix (t = 0)
    steady.vtu              the simulated final shape (steady unless status says otherwise)
    theory_first_order.vtu  reference + delta r of the exact first order
    theory_closed_form.vtu  reference + delta r of the Appendix closed form, as printed
    head.vtu                the head: sphere of radius a centred at (0, 0, -a)
    transient.pvd           with transient=True: the time series, ParaView's collection format
    transient/shape_0000.vtu ...  its frames

Coordinates are SI metres in the frame that co-moves with the head (helix
axis = z, clamp at s = 0). Displayed positions are ``x_ref + amplify * delta r``;
every point-data array is physical (SI, *not* amplified, computed from the
unamplified shape), so colours keep their meaning whatever ``amplify`` is.

Point data on every filament file (N values each)
-------------------------------------------------
s                        arclength of the node (m)
radius                   filament radius r (m), for ParaView's Tube filter
displacement_sim         x_sim - x_ref (m), the simulated final shape
displacement_theory      delta r of the exact first-order theory (m)
displacement_difference  displacement_sim - displacement_theory (m)
tangent                  unit tangent of the file's own (unamplified) shape: mean
                         of the two adjacent edge tangents, normalised (ends: the edge)
curvature                discrete curvature |kb_i| / l_i of the file's own shape,
                         kb_i = 2 t_{i-1} x t_i / (1 + t_{i-1} . t_i), l_i the Voronoi
                         length (1/m); end nodes copy their interior neighbour
twist                    only on ``reference.vtu`` and ``steady.vtu`` (theory and transient
                         frames carry no twist angles): Bergou's discrete twist strain
                         plus the reference helix twist, ``h sin(alpha) cos(alpha)/R0 +
                         (tau_i - taubar_i)/lbar_i``, tau_i = theta_i - theta_{i-1} + m_ref_i
                         (m_ref: the reference twist of the transported reference frames,
                         the same tau as the rod's elastic energy) (1/m); end nodes copy
                         their interior neighbour
internal_force           internal force F(s) (N), ``steady.vtu`` only (absent elsewhere)
internal_moment          internal moment M(s) (N m), ``steady.vtu`` only (absent elsewhere)

Field data (one tuple each)
---------------------------
The numeric swimmer parameters (``alpha_deg``, ``wavelength``, ``turns``,
``handedness``, ``filament_radius``, ``youngs_modulus`` and/or
``bending_stiffness``, ``twist_stiffness`` when given, ``viscosity``,
``head_radius``, ``torque``, ``rotation_rate``), codes for the strings
(``mode_code`` = index in :data:`rodsim.params.MODES`, ``translation_code``:
0 free, 1 held), derived ``R0``, ``L``, ``pitch``, ``EI``, ``GJ``, ``P``,
``reference_twist``; the run's ``U``, ``omega``, ``omega_head``, ``U0``,
``omega0``, ``delta_U``, ``delta_omega``, ``status_code`` (index in
:data:`rodsim.result.STATUSES`: 0 steady, 1 not_steady, 2 diverged,
3 solver_failed, 4 periodic), ``nodes``; ``amplify``; ``head_centre`` (3 components,
``(0, 0, -a)``: the head is taken centred on the axis just behind the clamp);
``shape_code`` (0 reference, 1 steady, 2 first order, 3 closed form,
4 transient frame, 5 head); ``theory_<key>`` for every numeric value of
``res.theory``; transient frames also carry ``TimeValue`` (s). Which
resolution a shape is: ``level`` (0: the base level, whose discrete steady
state ``steady.vtu`` shows, consistent with its twist and internal loads; the
transient frames are the base level's too) and ``levels_nodes`` (the node
count of every level, base first; several components). When the run was
extrapolated, the scalar field data (``U``, ``delta_U``, ...) are the
extrapolated values and ``error_estimate_delta_r`` (m) is the estimated error
of the extrapolated displacement; the displayed shape differs from it by the
base level's own discretisation error (``O(h^2)``, of the order of the
difference between the first two levels).

Free motion (``Swimmer.motion = "free"``) adds the lab frame (:func:`lab_frame_meshes`;
``Z`` along the rotation axis, the body origin at the lab origin at ``t = 0``, the
body ``e_z`` in the lab ``XZ`` plane then; :func:`rodsim.theory.free.lab_trajectory`)::

    trajectory.vtu          polyline of the body origin (clamp centre, on the helix axis)
                            over LAB_PERIODS rotation periods; point data ``time`` (s)
    trajectory_end.vtu      the same for the free end s = L
    lab.pvd                 the swimmer's steady shape in the lab frame at LAB_FRAMES
    lab/shape_0000.vtu ...  times over one period (field data ``TimeValue``, ``head_centre_lab``)

Past the loss of stability (``Result.status == "periodic"``, :mod:`rodsim.dynamics`) one period of
the periodic orbit, the base level's, as two time series::

    periodic.pvd            in the filament (body) frame: PERIODIC_DIR/shape_0000.vtu ...
    periodic_lab.pvd        in the lab frame (the body origin at the lab origin at t = 0, Z along
                            the helix axis then): PERIODIC_LAB_DIR/shape_0000.vtu ...

with point data ``s``, ``radius``, ``displacement_sim`` (x - x_ref) and ``displacement_from_steady``
(x - the unstable steady shape), field data ``TimeValue`` (s, from the section crossing), ``period``,
``shape_code`` 8 (body) or 9 (lab) and, in the lab frame, ``head_centre_lab``.

The folder's ``rodsim-export.json`` (the manifest) lists the files the export
wrote. A later export into the same folder replaces them and removes those of
its own earlier files it does not write again (e.g. an earlier transient
series); files it did not write are never touched.

Writes are atomic: each file goes to a hidden temporary name in its final
directory, is fsynced, then ``os.replace``-d onto its final name, so an
interrupted export never leaves a partial file under a final name (an old
complete file stays in place until its replacement is complete).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import meshio.vtu
import numpy as np

from .atomic import TMP_PREFIX, atomic_write
from .outdir import check_output_dir
from .params import MODES, MOTIONS, TRANSLATIONS, ConfigError
from .result import STATUSES

__all__ = [
    "check_target",
    "export_result",
    "FILAMENT_FILES",
    "HEAD_FILE",
    "PVD_FILE",
    "TRANSIENT_DIR",
    "SHAPE_CODES",
    "head_centre",
    "lab_frame_meshes",
    "TRAJECTORY_FILES",
    "LAB_PVD",
    "LAB_DIR",
    "PERIODIC_PVD",
    "PERIODIC_LAB_PVD",
    "periodic_meshes",
]

FILAMENT_FILES = ("reference.vtu", "steady.vtu", "theory_first_order.vtu", "theory_closed_form.vtu")
HEAD_FILE = "head.vtu"
PVD_FILE = "transient.pvd"
#: the export's own record of the files it wrote (it replaces its earlier output, and only that)
MANIFEST_FILE = "rodsim-export.json"
TRANSIENT_DIR = "transient"
SHAPE_CODES = {"reference": 0, "steady": 1, "first_order": 2, "closed_form": 3, "transient": 4, "head": 5,
               "trajectory": 6, "lab": 7, "periodic": 8, "periodic_lab": 9}
#: one period of a periodic attractor (body frame, lab frame)
PERIODIC_PVD, PERIODIC_DIR = "periodic.pvd", "periodic"
PERIODIC_LAB_PVD, PERIODIC_LAB_DIR = "periodic_lab.pvd", "periodic_lab"
TRAJECTORY_FILES = ("trajectory.vtu", "trajectory_end.vtu")
LAB_PVD = "lab.pvd"
LAB_DIR = "lab"
#: rotation periods covered by the trajectories, points per period, lab-frame shapes over one period
LAB_PERIODS, LAB_POINTS_PER_PERIOD, LAB_FRAMES = 3, 64, 8
_FRAME_FMT = "shape_{:04d}.vtu"
_TMP_PREFIX = TMP_PREFIX


# --------------------------------------------------------------------------
# target directory
# --------------------------------------------------------------------------
def check_target(directory, option: str = "--export") -> Path:
    """Validate an export directory before a run; create nothing (:func:`rodsim.outdir.check_output_dir`)."""
    return check_output_dir(directory, option)


# --------------------------------------------------------------------------
# atomic writes
# --------------------------------------------------------------------------
_atomic_write = atomic_write


def _field_data_xml(field_data: dict) -> str:
    """``<FieldData>`` element with ASCII arrays (``repr`` digits: exact round trip)."""
    lines = ["<FieldData>"]
    for name, arr in field_data.items():
        a = np.asarray(arr, dtype=np.float64)
        a2 = a.reshape(a.shape[0], -1) if a.ndim > 1 else a.reshape(-1, 1)
        vals = " ".join(repr(float(v)) for v in a2.ravel())
        comps = f' NumberOfComponents="{a2.shape[1]}"' if a2.shape[1] > 1 else ""
        lines.append(
            f'<DataArray type="Float64" Name={quoteattr(name)} NumberOfTuples="{a2.shape[0]}"{comps} '
            f'format="ascii">{vals}</DataArray>'
        )
    lines.append("</FieldData>")
    return "\n".join(lines) + "\n"


def _write_vtu(path: Path, mesh: meshio.Mesh) -> Path:
    """Write ``mesh`` with meshio's VTU writer (binary, zlib), then add its field data.

    meshio 5.3's VTU writer drops ``field_data``; the ``<FieldData>`` element
    is inserted into the temporary file before it is fsynced and renamed.
    """
    field_data = dict(mesh.field_data)
    bare = meshio.Mesh(mesh.points, mesh.cells, point_data=mesh.point_data)

    def w(tmp: Path) -> None:
        # meshio.vtu.write looked up at call time, so that tests can interrupt it
        meshio.vtu.write(str(tmp), bare, binary=True, compression="zlib")
        if not field_data:
            return
        text = tmp.read_text(encoding="utf-8")
        tag = "<UnstructuredGrid>"
        i = text.find(tag)
        if i < 0:
            raise RuntimeError(f"unexpected VTU layout from meshio in {tmp}")
        i += len(tag)
        text = text[:i] + "\n" + _field_data_xml(field_data) + text[i:]
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)

    return _atomic_write(path, w)


def _write_text(path: Path, text: str) -> Path:
    def w(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)

    return _atomic_write(path, w)


# --------------------------------------------------------------------------
# discrete geometry
# --------------------------------------------------------------------------
def _edges(x: np.ndarray):
    e = np.diff(x, axis=0)
    le = np.linalg.norm(e, axis=1)
    return e / le[:, None], le


def _node_tangents(x: np.ndarray) -> np.ndarray:
    """Unit tangents at the nodes: normalised mean of the adjacent edge tangents."""
    t, _ = _edges(x)
    out = np.empty_like(x)
    out[0], out[-1] = t[0], t[-1]
    m = t[:-1] + t[1:]
    out[1:-1] = m / np.linalg.norm(m, axis=1, keepdims=True)
    return out


def _pad_ends(interior: np.ndarray) -> np.ndarray:
    """Node values from interior values: each end copies its neighbour."""
    return np.concatenate([interior[:1], interior, interior[-1:]])


def _curvature(x: np.ndarray) -> np.ndarray:
    """``|kb_i| / l_i`` at the nodes (interior formula; ends copy their neighbour)."""
    t, le = _edges(x)
    kb = 2.0 * np.cross(t[:-1], t[1:]) / (1.0 + np.sum(t[:-1] * t[1:], axis=1))[:, None]
    lv = 0.5 * (le[:-1] + le[1:])
    return _pad_ends(np.linalg.norm(kb, axis=1) / lv)


def _reference_twist(sw) -> float:
    """Twist of the reference helix's Frenet frame, ``h sin(alpha) cos(alpha) / R0`` (1/m)."""
    return sw.handedness * math.sin(sw.alpha) * math.cos(sw.alpha) / sw.R0


def _twist(sw, x_ref: np.ndarray, x: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """``h sin a cos a / R0 + (tau_i - taubar_i) / lbar_i`` at the nodes (ends copy their neighbour).

    ``tau_i`` is the discrete twist of :func:`rodsim.rod.energy.bend_twist_strains`
    (``theta_i - theta_{i-1}`` plus the reference twist of the transported
    frames), ``taubar_i`` the same on the reference helix with ``theta = 0``.
    The result does not depend on the choice of the first reference director.
    """
    from .helix import bishop_frames
    from .rod.energy import bend_twist_strains

    tbar, _ = _edges(x_ref)
    hint = np.eye(3)[int(np.argmin(np.abs(tbar[0])))]
    tbar, ubar = bishop_frames(x_ref, hint)

    def cols(a):
        return (a[:, 0], a[:, 1], a[:, 2])

    def tau(xx, th):
        _, _, t = bend_twist_strains(
            cols(xx[:-2]), cols(xx[1:-1]), cols(xx[2:]), th[:-1], th[1:],
            cols(tbar[:-1]), cols(ubar[:-1]), cols(tbar[1:]), cols(ubar[1:]),
        )
        return np.asarray(t, float)

    zero = np.zeros(len(x_ref) - 1)
    _, le = _edges(x_ref)
    lbar = 0.5 * (le[:-1] + le[1:])
    strain = (tau(x, np.asarray(theta, float)) - tau(x_ref, zero)) / lbar
    return _pad_ends(strain + _reference_twist(sw))


# --------------------------------------------------------------------------
# meshes
# --------------------------------------------------------------------------
def head_centre(swimmer) -> np.ndarray:
    """Centre of the head sphere, ``(0, 0, -a)``: on the helix axis, just behind the clamp end."""
    return np.array([0.0, 0.0, -float(swimmer.head_radius)])


def _field_data(res, amplify: float, shape: str, time: float | None = None, level: int | None = None) -> dict:
    sw = res.swimmer
    fd: dict[str, float | np.ndarray] = {}
    for k, v in sw.to_dict().items():
        if isinstance(v, bool) or v is None or isinstance(v, str):
            continue
        fd[k] = v
    fd["mode_code"] = MODES.index(sw.mode)
    fd["motion_code"] = MOTIONS.index(getattr(sw, "motion", "axial"))
    fd["translation_code"] = TRANSLATIONS.index(sw.translation)
    fd.update(R0=sw.R0, L=sw.L, pitch=sw.pitch, EI=sw.EI, GJ=sw.GJ, P=sw.P, reference_twist=_reference_twist(sw))
    fd.update(
        U=res.U, omega=res.omega, omega_head=res.omega_head, U0=res.U0, omega0=res.omega0,
        delta_U=res.delta_U, delta_omega=res.delta_omega, wobble_angle_deg=res.wobble_angle_deg,
        orbit_radius=res.orbit_radius,
        status_code=STATUSES.index(res.status) if res.status in STATUSES else -1,
        nodes=res.nodes, amplify=amplify, shape_code=SHAPE_CODES[shape],
    )
    for k, v in (res.theory or {}).items():
        if isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool):
            fd[f"theory_{k}"] = v
    if time is not None:
        fd["TimeValue"] = time
    if level is None:  # the run's shapes are those of its base level (its x, theta, internal loads)
        level = 0
    fd["level"] = level
    if res.error_estimate and res.error_estimate.get("delta_r") is not None:
        fd["error_estimate_delta_r"] = res.error_estimate["delta_r"]
    out = {k: np.array([float(v)], dtype=np.float64) for k, v in fd.items()}
    out["levels_nodes"] = np.array([float(lv["nodes"]) for lv in res.levels] or [float(res.nodes)])
    out["head_centre"] = head_centre(sw).reshape(1, 3)
    for k in ("rotation_axis", "velocity", "angular_velocity"):
        v = getattr(res, k, None)
        if v is not None:
            out[k] = np.asarray(v, dtype=np.float64).reshape(1, 3)
    return out


def _filament_mesh(res, shape: str, delta: np.ndarray, common: dict, amplify: float,
                   theta=None, sim_loads: bool = False, time: float | None = None,
                   level: int | None = None) -> meshio.Mesh:
    x_phys = res.x_ref + delta
    points = res.x_ref + amplify * delta
    n = len(points)
    cells = [("line", np.column_stack([np.arange(n - 1), np.arange(1, n)]).astype(np.int64))]
    pd = dict(common)
    pd["tangent"] = _node_tangents(x_phys)
    pd["curvature"] = _curvature(x_phys)
    if theta is not None:
        pd["twist"] = _twist(res.swimmer, res.x_ref, x_phys, theta)
    if sim_loads:
        pd["internal_force"] = np.asarray(res.internal_force, float)
        pd["internal_moment"] = np.asarray(res.internal_moment, float)
    return meshio.Mesh(points, cells, point_data=pd, field_data=_field_data(res, amplify, shape, time, level))


def _head_mesh(res, amplify: float, n_lat: int = 24, n_lon: int = 48) -> meshio.Mesh:
    """Triangulated sphere of radius a at (0, 0, -a); a single vertex of radius 0 when a = 0."""
    a = float(res.swimmer.head_radius)
    c = head_centre(res.swimmer)
    fd = _field_data(res, amplify, "head")
    if a == 0.0:
        return meshio.Mesh(c.reshape(1, 3), [("vertex", np.zeros((1, 1), np.int64))],
                           point_data={"radius": np.zeros(1)}, field_data=fd)
    th = np.linspace(0.0, math.pi, n_lat + 1)[1:-1]
    ph = np.linspace(0.0, 2 * math.pi, n_lon, endpoint=False)
    T, Ph = np.meshgrid(th, ph, indexing="ij")
    ring = np.column_stack([np.sin(T).ravel() * np.cos(Ph).ravel(), np.sin(T).ravel() * np.sin(Ph).ravel(),
                            np.cos(T).ravel()])
    normals = np.vstack([[0.0, 0.0, 1.0], ring, [0.0, 0.0, -1.0]])
    pts = c + a * normals
    tri = []
    north, south = 0, len(normals) - 1

    def idx(i, j):
        return 1 + i * n_lon + (j % n_lon)

    for j in range(n_lon):
        tri.append((north, idx(0, j), idx(0, j + 1)))
        tri.append((south, idx(n_lat - 2, j + 1), idx(n_lat - 2, j)))
    for i in range(n_lat - 2):
        for j in range(n_lon):
            tri.append((idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)))
            tri.append((idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)))
    pd = {"radius": np.full(len(pts), a), "normals": normals}
    return meshio.Mesh(pts, [("triangle", np.array(tri, np.int64))], point_data=pd, field_data=fd)


def _transient_frames(res) -> list[tuple[float, np.ndarray]]:
    """``res.transient`` with strictly increasing times.

    Samples are ordered by time (stable); of samples with equal times only the
    last is kept (the solver appends the polished steady state at the time of
    its last step, which may also have been sampled).
    """
    frames = sorted(((float(t), np.asarray(x, float)) for t, x in res.transient), key=lambda f: f[0])
    out: list[tuple[float, np.ndarray]] = []
    for t, x in frames:
        if not math.isfinite(t):
            continue
        if out and t == out[-1][0]:
            out[-1] = (t, x)
        else:
            out.append((t, x))
    return out


def _write_series(out_dir: Path, sub: str, pvd: str, frames) -> list[Path]:
    """``frames`` (``[(t, mesh)]``) as VTU files in ``out_dir/sub`` and their PVD time series ``out_dir/pvd``;
    the paths written, the PVD last."""
    sdir = out_dir / sub
    sdir.mkdir(exist_ok=True)
    written, entries = [], []
    for k, (t, mesh) in enumerate(frames):
        name = _FRAME_FMT.format(k)
        written.append(_write_vtu(sdir / name, mesh))
        entries.append((t, f"{sub}/{name}"))
    written.append(_write_text(out_dir / pvd, _pvd_text(entries)))
    return written


def _pvd_text(entries: list[tuple[float, str]]) -> str:
    lines = [
        '<?xml version="1.0"?>',
        '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
        "  <Collection>",
    ]
    for t, rel in entries:
        lines.append(f'    <DataSet timestep="{t!r}" group="" part="0" file={quoteattr(rel)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    return "\n".join(lines)


def lab_frame_meshes(res, amplify: float = 1.0):
    """Free motion: the lab-frame trajectories and shapes of the steady screw motion.

    Returns ``(trajectories, frames)``: ``[(file name, mesh)]`` for
    :data:`TRAJECTORY_FILES` (polylines over :data:`LAB_PERIODS` periods, point data
    ``time`` [s]) and ``[(time, mesh)]`` for :data:`LAB_FRAMES` shapes over one period
    (the steady shape, displayed as ``x_ref + amplify delta r`` in the body frame, then
    moved). Lab frame and gauge of :func:`rodsim.theory.free.lab_trajectory`. SI.
    """
    from .theory.free import lab_trajectory

    V, Om, n = (np.asarray(getattr(res, k), float) for k in ("velocity", "angular_velocity", "rotation_axis"))
    w = float(Om @ n)
    period = 2.0 * math.pi / abs(w)
    x_ref = np.asarray(res.x_ref, float)
    body = x_ref + amplify * (np.asarray(res.x, float) - x_ref)
    t = np.linspace(0.0, LAB_PERIODS * period, LAB_PERIODS * LAB_POINTS_PER_PERIOD + 1)
    track, _ = lab_trajectory(V, Om, n, t, np.vstack([np.zeros(3), body[-1]]))
    trajectories = []
    for name, k in zip(TRAJECTORY_FILES, (0, 1)):
        pts = track[:, k, :]
        cells = [("line", np.column_stack([np.arange(len(t) - 1), np.arange(1, len(t))]).astype(np.int64))]
        fd = _field_data(res, amplify, "trajectory")
        fd["period"] = np.array([period])
        trajectories.append((name, meshio.Mesh(pts, cells, point_data={"time": t}, field_data=fd)))
    tf = np.arange(LAB_FRAMES) * period / LAB_FRAMES
    shapes, _ = lab_trajectory(V, Om, n, tf, np.vstack([body, head_centre(res.swimmer)]))
    frames = []
    nb = len(body)
    s = np.asarray(res.s, float)
    for k, tk in enumerate(tf):
        pts = shapes[k, :nb, :]
        cells = [("line", np.column_stack([np.arange(nb - 1), np.arange(1, nb)]).astype(np.int64))]
        fd = _field_data(res, amplify, "lab", time=float(tk))
        fd["head_centre_lab"] = shapes[k, nb, :].reshape(1, 3)
        pd = {"s": s, "radius": np.full(nb, float(res.swimmer.filament_radius))}
        frames.append((float(tk), meshio.Mesh(pts, cells, point_data=pd, field_data=fd)))
    return trajectories, frames


def periodic_meshes(res, amplify: float = 1.0):
    """One period of a periodic attractor: ``(body, lab)``, each a list of ``(time, mesh)`` (SI).

    Displayed positions ``x_ref + amplify (x - x_ref)``; the lab frame places the body-frame
    shape by ``Q(t)`` and ``x0(t)`` of :attr:`rodsim.result.Result.attractor_frames`.
    """
    fr = res.attractor_frames
    x_ref = np.asarray(res.x_ref, float)
    x_star = np.asarray(res.x, float)
    s = np.asarray(res.s, float)
    c_head = head_centre(res.swimmer)
    body, lab = [], []
    nb = len(s)
    cells = [("line", np.column_stack([np.arange(nb - 1), np.arange(1, nb)]).astype(np.int64))]
    for k, t in enumerate(fr["t"]):
        x = np.asarray(fr["x"][k], float)
        shown = x_ref + amplify * (x - x_ref)
        pd = {"s": s, "radius": np.full(nb, float(res.swimmer.filament_radius)), "displacement_sim": x - x_ref,
              "displacement_from_steady": x - x_star}
        for code, frame, pts in (("periodic", body, shown),
                                 ("periodic_lab", lab, shown @ fr["Q"][k].T + fr["x0"][k])):
            fd = _field_data(res, amplify, code, time=float(t))
            fd["period"] = np.array([float(fr["period"])])
            if code == "periodic_lab":
                fd["head_centre_lab"] = (fr["Q"][k] @ c_head + fr["x0"][k]).reshape(1, 3)
            frame.append((float(t), meshio.Mesh(pts, cells, point_data=dict(pd), field_data=fd)))
    return body, lab


# --------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------
def export_result(res, directory, amplify: float = 1.0, transient: bool = False) -> list[Path]:
    """Write the shapes of one run as VTK XML files for ParaView.

    Parameters
    ----------
    res : rodsim.result.Result
        A finished run (``s``, ``x_ref``, ``x``, ``theta``, internal loads);
        ``res.theory`` (from :func:`rodsim.theory.summary`) is copied into the
        field data when present.
    directory : str or path-like
        Output directory, created (with parents) when missing.
    amplify : float
        Displacement amplification of the displayed shapes: points are
        ``x_ref + amplify * delta r`` (recorded as field data ``amplify``).
        Point-data arrays stay physical (unamplified).
    transient : bool
        Also write ``transient/shape_NNNN.vtu`` (one per sample of
        ``res.transient``, times strictly increasing) and the collection
        ``transient.pvd`` (written last). Frames ``shape_NNNN.vtu`` of an
        earlier export to the same directory beyond the new count are removed.

    Returns
    -------
    list of pathlib.Path
        The files written, in order: the four filament files, ``head.vtu``,
        then (transient) the frames and ``transient.pvd``, then (free motion)
        the trajectories, the lab-frame shapes and ``lab.pvd``, then (a periodic
        attractor) its period in the body frame and ``periodic.pvd``, in the lab
        frame and ``periodic_lab.pvd``.

    Raises
    ------
    rodsim.params.ConfigError
        For an invalid ``directory`` or ``amplify``.
    ValueError
        When ``res`` carries no shape, or ``transient=True`` without samples.
    """
    from . import theory

    try:
        amp = float(amplify)
    except (TypeError, ValueError):
        raise ConfigError("--amplify", amplify, "allowed: a finite number > 0") from None
    if isinstance(amplify, bool) or not math.isfinite(amp) or amp <= 0.0:
        raise ConfigError("--amplify", amplify, "allowed: a finite number > 0")
    if res.x is None or res.x_ref is None or res.s is None:
        raise ValueError("export_result: the result carries no shape (x, x_ref, s)")
    if transient and not res.transient:
        raise ValueError("export_result: transient=True needs res.transient (run with transient_samples > 0)")
    out_dir = check_target(directory)
    out_dir.mkdir(parents=True, exist_ok=True)

    sw = res.swimmer
    s = np.asarray(res.s, float)
    x_ref = np.asarray(res.x_ref, float)
    d_sim = np.asarray(res.x, float) - x_ref
    d_fo = np.asarray(theory.first_order_shape(sw, s), float)
    d_cf = np.asarray(theory.closed_form_shape(sw, s), float)
    common = {
        "s": s,
        "radius": np.full(len(s), float(sw.filament_radius)),
        "displacement_sim": d_sim,
        "displacement_theory": d_fo,
        "displacement_difference": d_sim - d_fo,
    }
    zero_theta = np.zeros(len(s) - 1)
    written: list[Path] = []
    jobs = [
        ("reference.vtu", _filament_mesh(res, "reference", np.zeros_like(d_sim), common, amp, theta=zero_theta)),
        ("steady.vtu", _filament_mesh(res, "steady", d_sim, common, amp, theta=res.theta, sim_loads=True)),
        ("theory_first_order.vtu", _filament_mesh(res, "first_order", d_fo, common, amp)),
        ("theory_closed_form.vtu", _filament_mesh(res, "closed_form", d_cf, common, amp)),
        (HEAD_FILE, _head_mesh(res, amp)),
    ]
    earlier = _manifest_files(out_dir)
    for name, mesh in jobs:
        written.append(_write_vtu(out_dir / name, mesh))

    if transient:
        meshes = ((t, _filament_mesh(res, "transient", x - x_ref, common, amp, time=t, level=0))
                  for t, x in _transient_frames(res))  # built as written: one frame's mesh in memory at a time
        written += _write_series(out_dir, TRANSIENT_DIR, PVD_FILE, meshes)
    if getattr(res, "motion", "axial") == "free" and res.velocity is not None:
        trajectories, frames = lab_frame_meshes(res, amp)
        for name, mesh in trajectories:
            written.append(_write_vtu(out_dir / name, mesh))
        written += _write_series(out_dir, LAB_DIR, LAB_PVD, frames)
    if getattr(res, "attractor_frames", None) is not None:
        body, lab = periodic_meshes(res, amp)
        written += _write_series(out_dir, PERIODIC_DIR, PERIODIC_PVD, body)
        written += _write_series(out_dir, PERIODIC_LAB_DIR, PERIODIC_LAB_PVD, lab)
    _replace_manifest(out_dir, written, earlier)
    return written


def _manifest_files(out_dir: Path) -> set[str]:
    """The files an earlier export to ``out_dir`` wrote (relative paths from its manifest; empty if none)."""
    try:
        data = json.loads((out_dir / MANIFEST_FILE).read_text(encoding="utf-8"))
        files = data["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return set()
    return {f for f in files if isinstance(f, str) and f and not f.startswith(("/", "..")) and ".." not in f}


def _replace_manifest(out_dir: Path, written: list[Path], earlier: set[str]) -> None:
    """Remove what the earlier export wrote and this one did not, then record this export's files.

    The export owns only the files its manifest lists: anything else in the folder is left alone.
    """
    from .version import __version__

    now = {p.relative_to(out_dir).as_posix() for p in written}
    for rel in sorted(earlier - now):
        p = out_dir / rel
        if p.is_file() and not p.is_symlink():
            p.unlink()
    for sub in (TRANSIENT_DIR, LAB_DIR):
        tdir = out_dir / sub
        if tdir.is_dir() and not any(tdir.iterdir()):
            tdir.rmdir()
    _write_text(out_dir / MANIFEST_FILE, json.dumps(
        {"rodsim": __version__, "files": sorted(now)}, indent=1) + "\n")
