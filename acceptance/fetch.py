"""Fetch the public MuJoCo models the acceptance tasks use, into a git-ignored cache.

    python acceptance/fetch.py [--cache DIR]

Downloads dm_control's and gymnasium's wheels from PyPI with ``pip download --no-deps`` (they
are never installed, and aomj does not depend on them), unpacks their MJCF files with the
files they include, and writes the one derived model a task needs: dm_control's manipulator
with only the ball and its target, as dm_control's own ``manipulator.make_model`` builds it for
``bring_ball``. Running it again reuses what is there.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
CACHE = HERE / ".cache"
#: the releases the task specs were written against
PACKAGES = {"dm_control": "dm_control==1.0.54", "gymnasium": "gymnasium==1.4.0"}
#: where each package keeps its MJCF files inside its wheel, and where they go in the cache
MEMBERS = {"dm_control": ("dm_control/suite/", "dm_control/suite"),
           "gymnasium": ("gymnasium/envs/mujoco/assets/", "gymnasium/assets")}
#: dm_control's manipulator props; bring_ball keeps the ball and its target
MANIPULATOR_PROPS = {"ball", "target_ball", "cup", "peg", "target_peg", "slot"}


def download(cache: Path) -> dict[str, Path]:
    """The wheel of each package, downloaded unless already in ``cache/wheels``."""
    wheels = cache / "wheels"
    wheels.mkdir(parents=True, exist_ok=True)
    out = {}
    for name, req in PACKAGES.items():
        version = req.split("==")[1]
        found = sorted(wheels.glob(f"{name}-{version}-*.whl"))
        if not found:
            subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps", "--only-binary", ":all:",
                            "-d", str(wheels), req], check=True)
            found = sorted(wheels.glob(f"{name}-{version}-*.whl"))
        if not found:
            raise SystemExit(f"fetch: pip left no wheel for {req} in {wheels}")
        out[name] = found[-1]
    return out


def extract(wheel: Path, prefix: str, dest: Path) -> list[Path]:
    """The ``.xml`` files under ``prefix`` in ``wheel`` (with their folders, so includes such as
    ``./common/materials.xml`` resolve), written under ``dest``."""
    written = []
    with zipfile.ZipFile(wheel) as z:
        for info in z.infolist():
            if info.filename.startswith(prefix) and info.filename.endswith(".xml"):
                target = dest / info.filename[len(prefix):]
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(z.read(info))
                written.append(target)
    return written


def manipulator_bring_ball(suite: Path) -> Path:
    """dm_control's manipulator.xml without the props bring_ball does not use."""
    tree = ET.parse(suite / "manipulator.xml")
    world = tree.getroot().find("worldbody")
    assert world is not None
    for body in list(world.findall("body")):
        if body.get("name") in MANIPULATOR_PROPS - {"ball", "target_ball"}:
            world.remove(body)
    out = suite / "manipulator_bring_ball.xml"
    tree.write(out)
    return out


def fetch(cache: Path = CACHE) -> Path:
    """Download and unpack everything; returns the cache folder."""
    wheels = download(cache)
    for name, wheel in wheels.items():
        prefix, sub = MEMBERS[name]
        extract(wheel, prefix, cache / sub)
    manipulator_bring_ball(cache / MEMBERS["dm_control"][1])
    return cache


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", type=Path, default=CACHE, help="where the wheels and models go")
    args = ap.parse_args()
    cache = fetch(args.cache)
    n = len(list(cache.rglob("*.xml")))
    print(f"{n} MJCF files under {cache}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
