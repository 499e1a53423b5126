"""Packaging: setup.py and package.xml agree, entry points resolve, colcon builds the package.

setup.py is executed with ``setuptools.setup`` replaced by a recorder, so the test sees exactly the
arguments a build would get (data_files globbed from the real tree, console scripts, package data).
"""

from __future__ import annotations

import glob
import importlib
import importlib.util
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "cspine_ros"

#: package.xml exec_depends required by the design (issue 2): ROS interfaces + rosdep keys of the
#: Python libraries the package imports.
REQUIRED_EXEC_DEPENDS = {
    "rclpy",
    "sensor_msgs",
    "geometry_msgs",
    "std_msgs",
    "diagnostic_msgs",
    "visualization_msgs",
    "std_srvs",
    "rosgraph_msgs",
    "python3-numpy",
    "python3-scipy",
    "python3-yaml",
}
#: install_requires distribution → the rosdep key package.xml must name for it.
ROSDEP_KEY = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "numba": "python3-numba",
    "pyyaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "tqdm": "python3-tqdm",
    "rosbags": "python3-rosbags-pip",
    "mcap": "python3-mcap-pip",
    "mcap-ros2-support": "python3-mcap-ros2-support-pip",
}


def _run_setup_py() -> dict[str, Any]:
    import setuptools

    captured: dict[str, Any] = {}
    real_setup = setuptools.setup
    cwd = os.getcwd()
    setuptools.setup = lambda **kw: captured.update(kw)  # type: ignore[assignment]
    try:
        os.chdir(ROOT)
        code = compile((ROOT / "setup.py").read_text(), str(ROOT / "setup.py"), "exec")
        exec(code, {"__name__": "__main__", "__file__": str(ROOT / "setup.py")})
    finally:
        setuptools.setup = real_setup  # type: ignore[assignment]
        os.chdir(cwd)
    return captured


SETUP = _run_setup_py()
PKG_XML = ET.parse(ROOT / "package.xml").getroot()


def _console_scripts() -> list[tuple[str, str, str]]:
    out = []
    for entry in SETUP.get("entry_points", {}).get("console_scripts", []):
        name, target = (x.strip() for x in entry.split("=", 1))
        module, _, attr = target.partition(":")
        out.append((name, module.strip(), attr.strip()))
    return out


SCRIPTS = _console_scripts()


def _deps(tag: str) -> set[str]:
    return {e.text.strip() for e in PKG_XML.findall(tag) if e.text}


def test_setup_py_and_package_xml_agree() -> None:
    assert PKG_XML.tag == "package" and PKG_XML.get("format") == "3"
    assert SETUP["name"] == PKG_XML.findtext("name") == PACKAGE
    assert SETUP["version"] == PKG_XML.findtext("version")
    import cspine_ros

    assert cspine_ros.__version__ == SETUP["version"]
    assert PKG_XML.find("export/build_type") is not None
    assert PKG_XML.findtext("export/build_type") == "ament_python"
    assert PKG_XML.findtext("license") == SETUP["license"]
    maint = PKG_XML.find("maintainer")
    assert maint is not None and maint.get("email") == SETUP["maintainer_email"]


def test_package_xml_dependencies() -> None:
    exec_deps = _deps("exec_depend") | _deps("depend")
    missing = REQUIRED_EXEC_DEPENDS - exec_deps
    assert not missing, f"package.xml lacks exec_depend {sorted(missing)}"
    assert "python3-pytest" in _deps("test_depend") | _deps("depend")
    for req in SETUP["install_requires"]:
        dist = req.split(">")[0].split("=")[0].split("<")[0].split("[")[0].strip().lower()
        key = ROSDEP_KEY.get(dist)
        assert key is not None, f"no rosdep key known for install_requires entry {req!r}"
        assert key in exec_deps, f"install_requires {dist} has no exec_depend {key} in package.xml"


def test_ros_wheels_are_not_install_requires() -> None:
    """A machine with apt ROS must not get a second rclpy from pip."""
    for req in SETUP["install_requires"]:
        assert not req.lower().startswith(("ros-", "rclpy", "sensor", "geometry")), req


def test_ament_layout_is_installed() -> None:
    data = {dest: list(files) for dest, files in SETUP["data_files"]}
    assert (ROOT / "resource" / PACKAGE).is_file()
    assert f"resource/{PACKAGE}" in data["share/ament_index/resource_index/packages"]
    assert "package.xml" in data[f"share/{PACKAGE}"]
    installed = {Path(dest) / Path(f).name for dest, files in data.items() for f in files}
    for f in sorted((ROOT / "bags").rglob("*")):
        if f.is_file():
            rel = f.relative_to(ROOT)
            assert Path(f"share/{PACKAGE}") / rel in installed, f"{rel} is not installed by setup.py"
    cfg = (ROOT / "setup.cfg").read_text()
    assert f"install_scripts=$base/lib/{PACKAGE}" in cfg  # where `ros2 run` looks


def test_package_data_is_installed() -> None:
    """Every file under cspine_ros/data/ is matched by setup.py package_data (else installs lack it)."""
    pkg_dir = ROOT / PACKAGE
    patterns = SETUP.get("package_data", {}).get(PACKAGE, [])
    covered = {Path(p).resolve() for pat in patterns for p in glob.glob(str(pkg_dir / pat), recursive=True)}
    data_files = [p for p in (pkg_dir / "data").rglob("*") if p.is_file() and "__pycache__" not in p.parts]
    assert data_files, "cspine_ros/data/ is empty"
    missing = sorted(str(p.relative_to(pkg_dir)) for p in data_files if p.resolve() not in covered)
    assert not missing, (
        f"setup.py package_data[{PACKAGE!r}] = {patterns} does not install {missing}; "
        "add e.g. 'data/nbdl_15g_frontal/*'"
    )


@pytest.mark.parametrize(("name", "module", "attr"), SCRIPTS, ids=[s[0] for s in SCRIPTS])
def test_console_script_resolves(name: str, module: str, attr: str) -> None:
    assert module.startswith(f"{PACKAGE}.") and attr, f"{name}: malformed entry point"
    rel = Path(*module.split("."))
    assert (ROOT / rel).with_suffix(".py").is_file() or (ROOT / rel / "__init__.py").is_file(), (
        f"{name}: module {module} does not exist")
    mod = importlib.import_module(module)
    func = getattr(mod, attr, None)
    assert callable(func), f"{name}: {module}:{attr} is not a callable"


# --------------------------------------------------------------------------------------------
# colcon build
# --------------------------------------------------------------------------------------------

_IGNORE = shutil.ignore_patterns(
    ".git",
    ".venv",
    "build",
    "install",
    "log",
    "__pycache__",
    ".pytest_cache",
    ".ruff_cache",
    "*.egg-info",
    ".numba_cache",
    "out",
    "validation",
    "validation_out",
    "demo_out",
)


def test_colcon_build(tmp_path: Path) -> None:
    """`colcon build` of a copy of the package installs what `ros2 run` / ament need."""
    if importlib.util.find_spec("colcon_core") is None or importlib.util.find_spec("colcon_ros") is None:
        pytest.skip(
            "colcon is not installed in this environment (needs colcon-core, colcon-ros, "
            "colcon-python-setup-py from PyPI)"
        )
    src = tmp_path / "ws" / "src" / PACKAGE
    shutil.copytree(ROOT, src, ignore=_IGNORE)
    ws = tmp_path / "ws"
    env = dict(os.environ)
    env["COLCON_HOME"] = str(tmp_path / "colcon_home")
    env.pop("COLCON_DEFAULTS_FILE", None)
    cmd = [
        sys.executable,
        "-c",
        "import sys; from colcon_core.command import main; sys.exit(main())",
        "--log-base",
        str(ws / "log"),
        "build",
        "--base-paths",
        str(ws / "src"),
        "--build-base",
        str(ws / "build"),
        "--install-base",
        str(ws / "install"),
    ]
    proc = subprocess.run(cmd, cwd=ws, env=env, capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]

    prefix = ws / "install" / PACKAGE
    assert (prefix / "share" / PACKAGE / "package.xml").read_text() == (ROOT / "package.xml").read_text()
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE).is_file()
    for name, _, _ in SCRIPTS:
        assert (prefix / "lib" / PACKAGE / name).is_file(), f"lib/{PACKAGE}/{name} not installed"
    assert (prefix / "share" / PACKAGE / "bags" / "nbdl_1635" / "metadata.yaml").is_file()

    # What `ros2 run cspine_ros cspine-bag` does after sourcing the workspace: the installed copy runs.
    site = next((prefix / "lib").glob("python3*/site-packages"))
    run_env = dict(env, PYTHONPATH=str(site))
    where = subprocess.run(
        [sys.executable, "-c", "import cspine_ros.pulses as p; print(p.__file__); p.nbdl_t1_imu(1635)"],
        env=run_env,
        cwd=ws,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert where.returncode == 0, where.stderr[-2000:]
    assert where.stdout.strip().startswith(str(site)), where.stdout
    info = subprocess.run(
        [
            sys.executable,
            str(prefix / "lib" / PACKAGE / "cspine-bag"),
            "info",
            str(prefix / "share" / PACKAGE / "bags" / "frontal_56kmh"),
        ],
        env=run_env,
        cwd=ws,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert info.returncode == 0, info.stderr[-2000:]
    assert "peak resultant acceleration: 31.72 g" in info.stdout
