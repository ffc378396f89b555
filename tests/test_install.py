"""The README's two set-up commands, on a clean copy of the tree in a fresh virtualenv.

``.ci/run`` runs the test command itself on a clean clone in a fresh virtualenv; this test
runs the main command for real there, and the test command up to collecting the suite
(running the suite inside the suite would recurse).
"""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def setup_commands():
    text = (ROOT / "README.md").read_text()
    section = text.split("## Set up on a fresh machine", 1)[1].split("\n## ", 1)[0]
    return [b.strip() for b in re.findall(r"```bash\n(.*?)```", section, flags=re.S)]


def test_readme_gives_exactly_two_setup_commands_and_ci_runs_the_test_one():
    cmds = setup_commands()
    assert len(cmds) == 2
    assert all("\n" not in c for c in cmds)
    main_cmd, test_cmd = cmds
    assert main_cmd.startswith("pip install -e . && insbench ")
    assert test_cmd.startswith('pip install -e ".[test]" && pytest')
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert test_cmd in [line.strip() for line in ci]


def _tree_files():
    try:
        out = subprocess.run(
            ["git", "ls-files", "--cached", "--others", "--exclude-standard"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.split("\n")
        return [f for f in out if f and (ROOT / f).is_file()]
    except (OSError, subprocess.CalledProcessError):
        return [
            str(p.relative_to(ROOT))
            for p in ROOT.rglob("*")
            if p.is_file() and ".venv" not in p.parts
        ]


def _copy_compiled_kernels(src: Path) -> None:
    """Copy this tree's compiled numba kernels into the copy ``src``'s cache.

    The copy's sources are these, so its cache folder has the same name
    (:func:`ins.numba_cache_dir`), and numba checks each kernel by its source file's hash;
    only the sub-folder, named by the source folder's path, differs. Without this the main
    command compiles the filter for a minute of the suite's time, which the suite's own
    first aided run compiles already. Where there is nothing to copy (a cold cache, a
    cache the user chose, another numba) the command compiles, as on a fresh machine.
    """
    import ins

    try:  # numba's own naming of a source folder's sub-folder (private: may move)
        from numba.core.caching import _CacheLocator

        subpath = _CacheLocator.get_suitable_cache_subpath
    except (ImportError, AttributeError):
        return
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    here, there = ins.numba_cache_dir(ROOT / "ins"), ins.numba_cache_dir(src / "ins")
    if here.name != there.name:
        return

    def sub(tree: Path) -> str:
        return str(subpath(str(tree / "ins" / "errorstate.py")))

    if not (here / sub(ROOT)).is_dir():
        return
    shutil.copytree(here / sub(ROOT), there / sub(src))


@pytest.mark.slow
@pytest.mark.skipif(
    os.environ.get("INSBENCH_SKIP_INSTALL_TEST") == "1", reason="INSBENCH_SKIP_INSTALL_TEST=1"
)
def test_readme_commands_work_in_a_fresh_virtualenv(tmp_path):
    src = tmp_path / "insbench"
    for f in _tree_files():
        (src / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, src / f)
    _copy_compiled_kernels(src)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env["MPLBACKEND"] = "Agg"
    main_cmd, test_cmd = setup_commands()

    def sh(cmd):
        p = subprocess.run(
            ["bash", "-c", cmd], cwd=src, env=env, capture_output=True, text=True, timeout=1500
        )
        assert p.returncode == 0, f"{cmd}\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}"
        return p

    sh(main_cmd)
    assert (src / "runs" / "trial" / "metrics.json").is_file()
    assert (src / "runs" / "trial" / "track.png").is_file()
    sh(test_cmd.replace("&& pytest", "&& pytest --collect-only -q -p no:cacheprovider", 1))
    # The wheel install finds the models too, from any working directory.
    p = sh(f"cd {tmp_path} && python -c 'import models; print(models.CAR_XML.is_file())'")
    assert p.stdout.strip() == "True"


@pytest.mark.slow
def test_wheel_ships_models_scenarios_and_profiles(tmp_path):
    import zipfile

    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-w",
            str(tmp_path),
            str(ROOT),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    (wheel,) = tmp_path.glob("insbench-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for f in (
        "models/car.xml",
        "models/lawn.xml",
        "models/__init__.py",
        "bench/scenarios/triangle-3.toml",
        "bench/scenarios/static-60.toml",
        "bench/profiles/paper.toml",
        "bench/profiles/ideal.toml",
    ):
        assert f in names, f
    assert not any(n.startswith("tests/") for n in names)
