"""Contracts between the packages: ins never imports mujoco or bench."""

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ins_sources_do_not_import_mujoco_or_bench():
    offenders = []
    for path in (ROOT / "ins").rglob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            for n in names:
                if n.split(".")[0] in ("mujoco", "bench"):
                    offenders.append(f"{path.relative_to(ROOT)}: {n}")
    assert offenders == []


def test_importing_every_ins_module_loads_neither_mujoco_nor_bench():
    code = (
        "import importlib, pkgutil, sys, ins\n"
        "for m in pkgutil.walk_packages(ins.__path__, 'ins.'):\n"
        "    importlib.import_module(m.name)\n"
        "bad = [m for m in ('mujoco', 'bench') if m in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_the_numba_cache_follows_every_source_its_kernels_depend_on(tmp_path):
    # numba checks the stamp of a kernel's own file only: the filter loop in errorstate.py
    # would go on running the old code of a measurement kernel edited in measurements.py
    # (measured: 0.342 m against 0.365 m from a fresh cache, the same sources). So the
    # cache's folder is named by every source the kernels depend on: edit one, it moves.
    import shutil

    import ins

    src = tmp_path / "ins"
    src.mkdir()
    for f in (ROOT / "ins").glob("*.py"):
        shutil.copy(f, src / f.name)
    first = ins.numba_cache_dir(src)
    assert first == ins.numba_cache_dir(src) and first.parent == src / "__pycache__"
    assert first.name.startswith("numba-")
    kernel = src / "measurements.py"
    kernel.write_text(kernel.read_text() + "\n# edited\n")
    assert ins.numba_cache_dir(src) != first
    assert ins.numba_cache_dir(ROOT / "ins") != first  # the copy's edit is not the tree's
    # the kernels' own modules and what they import move it; the pure-Python ones do not
    # (no recompile of about a minute after an edit of the aids' schedule)
    names = {f.name for f in ins._kernel_sources(src)}
    assert {"errorstate.py", "measurements.py", "kalman.py", "strapdown.py"} <= names
    assert {"earth.py", "attitude.py", "imu_model.py"} <= names  # imported by kernels
    assert not {"aids.py", "pipeline.py", "io.py", "scoring.py", "detect.py"} & names
    for name, moves in (("earth.py", True), ("aids.py", False), ("scoring.py", False)):
        before = ins.numba_cache_dir(src)
        (src / name).write_text((src / name).read_text() + "\n# edited\n")
        assert (ins.numba_cache_dir(src) != before) is moves, name
    imported = src / "calibrate.py"  # a module that a kernel module starts to import
    before = ins.numba_cache_dir(src)
    kalman = src / "kalman.py"
    kalman.write_text("from ins import calibrate  # noqa\n" + kalman.read_text())
    moved = ins.numba_cache_dir(src)
    imported.write_text(imported.read_text() + "\n# edited\n")
    assert before != moved != ins.numba_cache_dir(src)
    kalman.write_text("import ins  # noqa\n" + kalman.read_text())  # reaches every module
    assert {f.name for f in ins._kernel_sources(src)} == {f.name for f in src.glob("*.py")}


def test_importing_ins_points_numba_at_that_folder_unless_the_user_did(tmp_path):
    # ``import ins`` alone loads no numba (a CLI's --help, ins.atomic); the kernels' modules
    # point it at the folder as they import it (ins._numba)
    light = "import sys, ins, ins.atomic; print('numba' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", light], capture_output=True, text=True,
                          check=True).stdout.strip() == "False"  # fmt: skip
    code = (
        "import ins, ins.errorstate, numba.core.config as c; print(c.CACHE_DIR); "
        "print(ins.numba_cache_dir())"
    )
    env = {k: v for k, v in __import__("os").environ.items() if k != "NUMBA_CACHE_DIR"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env).stdout.split("\n")  # fmt: skip
    assert out[0] == out[1] and "numba-" in out[0]
    env["NUMBA_CACHE_DIR"] = str(tmp_path)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env).stdout.split("\n")  # fmt: skip
    assert out[0] == str(tmp_path)
