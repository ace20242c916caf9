"""Vehicles as data: the built-in vehicles and the user's own MJCF files.

A scenario's ``[[vehicles]]`` entry names its vehicle with ``vehicle = "..."``: a built-in name
(:data:`BUILTIN`; ``ardrone`` is the default) or the path of an MJCF file (relative to the
scenario file). ``mjquad run --vehicle NAME|FILE`` sets it for every vehicle of a scenario.

How a vehicle file is composed into the scene (:func:`mjquad.model.world.make_vehicle`), one rule
for each thing the vehicle file and the arena could both set:

- the file must hold one vehicle: one top-level body (with any bodies below it) and no other
  top-level geoms; the body is placed at the vehicle's start, level (its ``pos``/``quat`` in the
  file are not used);
- free joint: the scene gives the vehicle one, on the attachment frame; a free joint of the
  file's top-level body is removed for it (so there is exactly one);
- ``<option>``, ``<size>``, ``<visual>``, ``<statistic>`` and ``<keyframe>`` of the file are
  removed: the arena and the scenario own the physics (timestep = ``physics_dt_s``, Euler
  integrator, gravity), the rendering and the initial state;
- ``<compiler angle>``: the built-in vehicles use no angle-valued attribute; a user's file keeps
  its meaning (MuJoCo's default is degrees) and the arena takes that unit; two user files with
  different units cannot share a scene (an error);
- a vehicle without a camera named ``chase`` gets one, placed at a distance that scales with its
  hull radius.

Everything removed or added is reported (the ``notes`` of each vehicle), written into the
resolved scenario and ``metrics.json``: nothing is dropped silently.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from mjquad.errors import ConfigError
from mjquad.files import describe_size, input_file_size
from mjquad.scenario.limits import MAX_MJCF_FILE_BYTES, MAX_VEHICLE_FILES_BYTES

__all__ = [
    "ASSETS_DIR",
    "DEFAULT_VEHICLE",
    "BuiltinVehicle",
    "BUILTIN",
    "is_builtin",
    "is_builtin_path",
    "resolve_path",
    "check_vehicle_spec",
    "referenced_files",
    "check_vehicle_files",
    "copy_vehicle_files",
]

#: The MJCF assets: inside the package when installed (pyproject.toml maps assets/ to
#: mjquad/assets), the repository's top-level assets/ in a checkout or an editable install.
_PACKAGE_DIR = Path(__file__).resolve().parents[1]  # mjquad/
ASSETS_DIR = _PACKAGE_DIR / "assets"
if not (ASSETS_DIR / "quadrotor.xml").exists():
    ASSETS_DIR = _PACKAGE_DIR.parent / "assets"

#: The default vehicle.
DEFAULT_VEHICLE = "ardrone"


@dataclasses.dataclass(frozen=True)
class BuiltinVehicle:
    """A vehicle shipped with mjquad (its file in ``assets/``, parameters and sources inside)."""

    name: str
    file: str
    what: str

    @property
    def path(self) -> Path:
        return ASSETS_DIR / self.file


#: The built-in vehicles, by name.
BUILTIN: dict[str, BuiltinVehicle] = {
    b.name: b
    for b in (
        BuiltinVehicle("ardrone", "quadrotor.xml", "AR.Drone 2.0-like with its indoor hull, '+' layout (the thesis' vehicle)"),
        BuiltinVehicle("micro-x", "micro_x.xml", "X-layout micro quadrotor of Crazyflie 2.x size"),
        BuiltinVehicle("heavy-x", "heavy_x.xml", "X-layout quadrotor of Skydio X2 size, centre of mass above the rotor plane"),
    )
}


def is_builtin(spec: str) -> bool:
    """Whether a vehicle spec names a built-in vehicle."""
    return spec in BUILTIN


def is_builtin_path(path: Path | str) -> bool:
    """Whether an MJCF file is one of the built-in vehicles' (they use no angle-valued attribute)."""
    return Path(path) in {b.path for b in BUILTIN.values()}


def resolve_path(spec: str, field: str = "vehicle", base_dir: Path | None = None) -> Path:
    """The MJCF file of a vehicle: a built-in's, or ``spec`` as a path (relative to ``base_dir``)."""
    if spec in BUILTIN:
        return BUILTIN[spec].path
    p = Path(spec)
    if not p.is_absolute() and base_dir is not None:
        p = Path(base_dir) / p
    expected = f"expected a built-in vehicle ({', '.join(BUILTIN)}) or the path of an MJCF .xml file, got {spec!r}"
    if p.suffix.lower() != ".xml":
        raise ConfigError(field, expected)
    try:  # a regular file of at most MAX_MJCF_FILE_BYTES, checked before anything opens it
        _check_mjcf_file(p, field)
    except OSError:
        raise ConfigError(field, f"{expected} (no such file {str(p)!r})") from None
    return p.resolve()


def _check_mjcf_file(p: Path, field: str) -> int:
    """An MJCF file (a vehicle's, or one it includes) checked before it is read: a regular file
    of at most :data:`~mjquad.scenario.limits.MAX_MJCF_FILE_BYTES`; its size [bytes].
    """
    return input_file_size(p, field, what="an MJCF vehicle file", max_bytes=MAX_MJCF_FILE_BYTES, limit="MAX_MJCF_FILE_BYTES")


def check_vehicle_spec(spec: object, field: str) -> str:
    """A ``vehicle`` value as written in a scenario: a non-empty string."""
    if not isinstance(spec, str) or not spec.strip():
        raise ConfigError(field, f"expected a built-in vehicle ({', '.join(BUILTIN)}) or the path of an MJCF file, got {spec!r}")
    return spec


#: Asset elements whose ``file`` attribute names a file, and the compiler directory each uses.
_ASSET_DIRS = {"mesh": "meshdir", "skin": "meshdir", "hfield": "assetdir", "texture": "texturedir"}


def referenced_files(src: Path, field: str = "vehicle") -> list[Path]:
    """The files a vehicle MJCF uses, relative to its directory: itself, its ``<include>`` s
    (recursively) and the ``file`` of its meshes, skins, height fields and textures (through the
    compiler's ``assetdir``/``meshdir``/``texturedir``, as MuJoCo resolves them). Each MJCF file
    is checked (a regular file of at most :data:`~mjquad.scenario.limits.MAX_MJCF_FILE_BYTES`)
    before it is parsed.
    """
    import xml.etree.ElementTree as ET

    src = Path(src).resolve()
    base = src.parent
    out: list[Path] = [Path(src.name)]
    todo, seen, dirs = [src], set(), {"assetdir": "", "meshdir": None, "texturedir": None}
    elements = []
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        try:
            _check_mjcf_file(f, field)
            tree = ET.parse(f)
        except OSError as e:
            raise ConfigError(field, f"{src}: uses {str(f)!r}, which cannot be read ({e.strerror or e})") from None
        except ET.ParseError as e:
            raise ConfigError(field, f"{f}: not a usable MJCF file ({e})") from None
        for el in tree.iter():
            if el.tag == "include" and el.get("file"):
                inc = (base / el.get("file")).resolve()
                out.append(Path(el.get("file")))
                todo.append(inc)
            elif el.tag == "compiler":
                for k in dirs:
                    if el.get(k) is not None:
                        dirs[k] = el.get(k)
            elif el.tag in _ASSET_DIRS and el.get("file"):
                elements.append((el.tag, el.get("file")))
    for tag, name in elements:
        sub = dirs[_ASSET_DIRS[tag]]
        sub = dirs["assetdir"] if sub is None else sub
        out.append(Path(sub) / name if sub else Path(name))
    return out


def check_vehicle_files(src: Path | str, field: str = "vehicle", *, beside: bool = False) -> list[Path]:
    """:func:`referenced_files` of a vehicle file, each checked before anything reads it: a
    regular file (each MJCF file at most :data:`~mjquad.scenario.limits.MAX_MJCF_FILE_BYTES`),
    together at most :data:`~mjquad.scenario.limits.MAX_VEHICLE_FILES_BYTES`; with ``beside``,
    each in the file's own directory (what a run directory can copy, :func:`copy_vehicle_files`).
    Every problem is a one-line ConfigError naming ``field``.
    """
    src = Path(src).resolve()
    files = referenced_files(src, field)
    total = 0
    for rel in files:
        if beside and (rel.is_absolute() or ".." in rel.parts):
            raise ConfigError(field, f"{src}: uses {str(rel)!r} outside its own directory; keep the files it uses beside it")
        try:
            total += input_file_size(src.parent / rel, field, what=f"a file of the vehicle {src.name}",
                                     max_bytes=MAX_VEHICLE_FILES_BYTES, limit="MAX_VEHICLE_FILES_BYTES")
        except OSError:
            raise ConfigError(field, f"{src}: uses {str(rel)!r}, which does not exist") from None
        if total > MAX_VEHICLE_FILES_BYTES:
            raise ConfigError(field, f"{src}: the files it uses hold more than MAX_VEHICLE_FILES_BYTES = "
                                     f"{describe_size(MAX_VEHICLE_FILES_BYTES)} (at {str(rel)!r}); expected a smaller vehicle")
    return files


def copy_vehicle_files(src: Path | str, dest_dir: Path) -> Path:
    """Copy a user's vehicle file and everything it uses (:func:`referenced_files`) into
    ``dest_dir`` with the same relative layout, so a run directory rebuilds exactly the vehicle
    that flew. Written into a temporary directory, then renamed into place. Returns the copy of
    the file.
    """
    import os
    import shutil
    import tempfile

    src = Path(src).resolve()
    files = check_vehicle_files(src, beside=True)
    dest_dir = Path(dest_dir)
    dest_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest_dir.name}.tmp.{os.getpid()}.", dir=dest_dir.parent))
    try:
        for rel in files:
            (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src.parent / rel, tmp / rel)
        if dest_dir.exists():
            shutil.rmtree(dest_dir)
        os.replace(tmp, dest_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return dest_dir / src.name
