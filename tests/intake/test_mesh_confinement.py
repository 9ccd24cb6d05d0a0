"""Mesh confinement: a URDF may only name mesh and texture files inside its own
folder tree, the package directories and the directories allowed; a secret file outside
is never opened and never embedded in an HTML export."""

from __future__ import annotations

import base64
import re
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from pdg_pin import PdgWarning, load_robot
from pdg_pin.cli import main
from pdg_pin.intake.meshes import known_library_roots, mesh_roots, package_root
from pdg_pin.intake.registry import shipped_models
from pdg_pin.intake.urdf import read_urdf

TOKEN = "SECRET-7f3a9c-MESH"
#: A one-triangle ASCII STL that every mesh loader reads: had it been embedded, the
#: page would carry these bytes (the token in its ``solid`` line).
SECRET_STL = (
    f"solid {TOKEN}\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 0.1 0 0\n"
    f"   vertex 0 0.1 0\n  endloop\n endfacet\nendsolid {TOKEN}\n"
)


#: A coordinate only the secret mesh has: the views send a mesh's triangles, not its file,
#: so what of the secret would reach a page is this vertex (as float32), not the token.
SECRET_VERTEX = 0.0731953


def _leaks(page: bytes) -> bool:
    """Whether a page's commands hold anything of the secret mesh file."""
    return TOKEN.encode() in page or np.float32(SECRET_VERTEX).tobytes() in page


@pytest.fixture
def layout(tmp_path, monkeypatch):
    """pkgs/arm_description/{urdf,meshes} (a ROS-style package) and a secret outside it."""
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    package = tmp_path / "pkgs" / "arm_description"
    (package / "urdf").mkdir(parents=True)
    (package / "urdf" / "meshes").mkdir()
    (package / "meshes").mkdir()
    (package / "urdf" / "meshes" / "inside.stl").write_text(SECRET_STL.replace(TOKEN, "inside"))
    (package / "meshes" / "link.stl").write_text(SECRET_STL.replace(TOKEN, "package"))
    secret = tmp_path / "home" / ".secret" / "key.stl"
    secret.parent.mkdir(parents=True)
    secret.write_text(SECRET_STL.replace("vertex 0.1 0 0", f"vertex {SECRET_VERTEX} 0 0"))
    (package / "urdf" / "meshes" / "link_to_secret.stl").symlink_to(secret)
    return package, secret


def _urdf(package: Path, filenames: list[str], *, texture: str | None = None) -> Path:
    """planar2 with one visual per file name on link1."""
    text = shipped_models()["planar2"].read_text()
    visuals = "".join(f'<visual><geometry><mesh filename="{f}"/></geometry></visual>' for f in filenames)
    if texture is not None:
        visuals += (
            f'<visual><geometry><box size="0.1 0.1 0.1"/></geometry>'
            f'<material name="tex"><texture filename="{texture}"/></material></visual>'
        )
    path = package / "urdf" / "arm.urdf"
    path.write_text(text.replace("</inertial>", "</inertial>" + visuals, 1))
    return path


def _filenames(text: str) -> list[str]:
    return re.findall(r'filename="([^"]*)"', text)


def _outside_names(secret: Path, package: Path) -> list[str]:
    relative = Path("..") / ".." / ".." / "home" / ".secret" / "key.stl"
    return [
        str(secret),  # absolute
        f"file://{secret}",
        str(relative),  # ../../../home/.secret/key.stl from pkgs/arm_description/urdf
        "package://arm_description/../../home/.secret/key.stl",
        "meshes/link_to_secret.stl",  # a symlink inside the tree to the secret
        "/etc/passwd",
    ]


def test_files_outside_the_allowed_roots_are_dropped_naming_them(layout):
    package, secret = layout
    outside = _outside_names(secret, package)
    inside = ["meshes/inside.stl", "package://arm_description/meshes/link.stl"]
    path = _urdf(package, inside + outside, texture=str(secret))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PdgWarning)
        document = read_urdf(path, package_dirs=[package.parent])
    messages = [str(w.message) for w in caught if issubclass(w.category, PdgWarning)]
    assert len(messages) == 2 and "lie outside the URDF's folder" in messages[0], messages
    # the material held only the refused texture: kept loadable, in a neutral colour
    assert "material(s) 'tex' held only a texture" in messages[1] and "neutral grey" in messages[1]
    for name in outside[:3]:
        assert f"'{name}'" in messages[0]
    assert set(document.refused_meshes) == set(outside) | {str(secret)}  # the texture too
    assert document.missing_meshes == ()
    assert ".secret" not in document.text and "passwd" not in document.text
    # the contract with the views: every file name left is absolute, resolved, existing, inside
    roots = mesh_roots(path.parent, [package.parent])
    kept = _filenames(document.text)
    assert sorted(kept) == sorted(str((package / p).resolve()) for p in ("urdf/meshes/inside.stl", "meshes/link.stl"))
    for name in kept:
        assert Path(name).is_absolute() and Path(name).resolve() == Path(name) and Path(name).is_file()
        assert any(Path(name).is_relative_to(root) for root in roots)


def test_without_package_dirs_the_description_package_is_allowed(layout):
    """``urdf/`` beside ``meshes/`` (a description package's layout) draws without
    package directories; everything outside the package is still refused."""
    package, secret = layout
    names = ["package://arm_description/meshes/link.stl", "../meshes/link.stl", "meshes/inside.stl"]
    path = _urdf(package, names + _outside_names(secret, package))
    with pytest.warns(PdgWarning) as caught:
        document = read_urdf(path)
    text = " ".join(str(w.message) for w in caught)
    assert "not found" not in text and "'../meshes/link.stl'" not in text
    assert "'../../../home/.secret/key.stl'" in text and "lie outside" in text
    link = str((package / "meshes" / "link.stl").resolve())
    assert _filenames(document.text) == [link, link, str(package / "urdf" / "meshes" / "inside.stl")]
    assert ".secret" not in document.text


def test_the_package_root_is_the_folder_of_package_xml_or_of_urdf(tmp_path, monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    plain = tmp_path / "downloads"  # neither urdf/ nor package.xml: its parent stays out
    (plain / "arm").mkdir(parents=True)
    (plain / "meshes").mkdir()
    (plain / "meshes" / "link.stl").write_text(SECRET_STL)
    assert package_root(plain / "arm") is None
    marked = tmp_path / "share" / "my_arm"  # package.xml naming another package than the folder
    (marked / "model" / "v2").mkdir(parents=True)
    (marked / "meshes").mkdir()
    (marked / "meshes" / "link.stl").write_text(SECRET_STL.replace(TOKEN, "marked"))
    (marked / "package.xml").write_text("<package><name>my_arm_description</name></package>")
    assert package_root(marked / "model" / "v2") == marked.resolve()
    for folder, names, kept in [
        (plain / "arm", ["../meshes/link.stl"], []),
        (
            marked / "model" / "v2",
            ["../../meshes/link.stl", "package://my_arm_description/meshes/link.stl"],
            [str((marked / "meshes" / "link.stl").resolve())] * 2,
        ),
    ]:
        path = folder / "arm.urdf"
        text = shipped_models()["planar2"].read_text()
        visuals = "".join(f'<visual><geometry><mesh filename="{f}"/></geometry></visual>' for f in names)
        path.write_text(text.replace("</inertial>", "</inertial>" + visuals, 1))
        with warnings.catch_warnings(record=True):
            warnings.simplefilter("always", PdgWarning)
            assert _filenames(read_urdf(path).text) == kept


def test_a_package_named_by_a_folder_above_the_urdf_resolves_inside_and_stays_confined(tmp_path, monkeypatch):
    """``package://kortex_description/arms/gen3/6dof/meshes/...`` from
    ``kortex_description/arms/gen3/6dof/urdf/`` (rtb-data's Kinova Gen3): the package is a folder
    above the URDF's, and the file lies in its description package (``6dof/``). A folder above
    named like the package does not widen the roots: the secret beside it stays refused."""
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    arm = tmp_path / "home" / "kortex_description" / "arms" / "gen3" / "6dof"
    (arm / "urdf").mkdir(parents=True)
    (arm / "meshes").mkdir()
    (arm / "meshes" / "link.stl").write_text(SECRET_STL.replace(TOKEN, "gen3"))
    secret = tmp_path / "home" / ".secret" / "key.stl"
    secret.parent.mkdir(parents=True)
    secret.write_text(SECRET_STL)
    inside = "package://kortex_description/arms/gen3/6dof/meshes/link.stl"
    outside = "package://home/.secret/key.stl"  # 'home' is a folder above the URDF's too
    path = _urdf(arm, [inside, outside])
    with pytest.warns(PdgWarning) as caught:
        document = read_urdf(path)
    text = " ".join(str(w.message) for w in caught)
    assert f"'{outside}'" in text and "lie outside" in text and f"'{inside}'" not in text
    assert _filenames(document.text) == [str((arm / "meshes" / "link.stl").resolve())]
    assert TOKEN not in document.text


def test_allow_mesh_dirs_widens_the_roots(layout):
    package, secret = layout
    path = _urdf(package, [str(secret), "../meshes/link.stl"])
    with warnings.catch_warnings():
        warnings.simplefilter("error", PdgWarning)
        robot = load_robot(path, allow_mesh_dirs=[secret.parent, package / "meshes"])
    assert _filenames(robot.urdf.text) == [str(secret.resolve()), str((package / "meshes" / "link.stl").resolve())]


def test_a_collada_file_naming_an_image_outside_is_dropped(layout):
    package, secret = layout
    image = secret.parent / "photo.png"
    image.write_bytes(b"\x89PNG secret")
    collada = (
        '<?xml version="1.0"?><COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">'
        '<library_images><image id="i"><init_from>{}</init_from></image></library_images></COLLADA>'
    )
    meshes = package / "urdf" / "meshes"
    (meshes / "evil.dae").write_text(collada.format(image))
    (meshes / "evil_relative.dae").write_text(collada.format("../../../../home/.secret/photo.png"))
    # an entity could spell the path: a COLLADA file with a DTD is not vetted, so dropped
    (meshes / "evil_entity.dae").write_text(
        f'<?xml version="1.0"?><!DOCTYPE COLLADA [<!ENTITY p "{image}">]>' + collada.format("&p;").split("?>", 1)[1]
    )
    (meshes / "tex.png").write_bytes(b"\x89PNG fine")
    (meshes / "fine.dae").write_text(collada.format("tex.png"))
    (meshes / "plain.dae").write_text('<?xml version="1.0"?><COLLADA version="1.4.1"/>')
    names = [
        "meshes/evil.dae",
        "meshes/evil_relative.dae",
        "meshes/evil_entity.dae",
        "meshes/fine.dae",
        "meshes/plain.dae",
    ]
    with pytest.warns(PdgWarning, match="lie outside"):
        document = read_urdf(_urdf(package, names))
    assert set(document.refused_meshes) == set(names[:3])
    assert [Path(f).name for f in _filenames(document.text)] == ["fine.dae", "plain.dae"]


def test_known_model_libraries_are_allowed():
    pytest.importorskip("example_robot_data")
    (root,) = known_library_roots()
    with warnings.catch_warnings():
        warnings.simplefilter("error", PdgWarning)
        robot = load_robot("ur5")
    kept = _filenames(robot.urdf.text)
    meshes = [f for f in kept if f.endswith((".dae", ".stl"))]
    assert meshes and all(Path(f).is_relative_to(root) and Path(f).is_file() for f in meshes)


def test_a_refused_secret_is_never_opened(layout):
    """Python opens nothing outside (audit hook); Pinocchio never sees the name."""
    package, secret = layout
    path = _urdf(package, [*_outside_names(secret, package), "meshes/inside.stl"])
    opened: list[str] = []
    active = [True]

    def hook(event, args):
        if active[0] and event == "open" and args and isinstance(args[0], (str, bytes, Path)):
            opened.append(str(args[0]))

    sys.addaudithook(hook)  # cannot be removed: made inert below
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PdgWarning)
            robot = load_robot(path)
            from pdg_pin.views.geometry import visual_model

            geometry = visual_model(robot)
    finally:
        active[0] = False
    assert not [p for p in opened if ".secret" in p or "passwd" in p], opened
    assert [Path(o.meshPath).name for o in geometry.geometryObjects if o.meshPath.endswith(".stl")] == ["inside.stl"]


def _embedded(html: str) -> bytes:
    """Every command of an exported page, decoded."""
    payloads = re.findall(r'^"([A-Za-z0-9+/=]+)",?$', html, re.MULTILINE)
    assert payloads
    return b"".join(base64.b64decode(p) for p in payloads)


@pytest.mark.parametrize("allowed", [False, True], ids=["confined", "allowed"])
def test_simulate_html_never_embeds_a_secret(allowed, layout, capsys):
    pytest.importorskip("meshcat")
    package, secret = layout
    path = _urdf(package, [str(secret)])
    out = package.parent / "run.html"
    argv = [
        "simulate",
        str(path),
        "--method",
        "4",
        "--qd",
        "0.5",
        "0.2",
        "--duration",
        "0.05",
        "--samples",
        "8",
        "--no-refine",
        "--html",
        str(out),
        "--quiet",
    ]
    if allowed:  # the positive control: the same mesh, allowed, is in the page
        argv += ["--allow-mesh-dir", str(secret.parent)]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 0, err
    assert _leaks(_embedded(out.read_text())) is allowed
    assert ("lie outside" in err) is not allowed
