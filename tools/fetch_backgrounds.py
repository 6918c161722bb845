"""Fetch photographic backgrounds for ``cablekit simulate masks --backgrounds``.

Downloads the wallpaper packages of Debian (``apt-get download``, no
installation, no root needed) and unpacks them with ``dpkg-deb``. One image
is kept per wallpaper (the largest of its sizes), shrunk to at most 2048 px
and written as JPEG; images that are almost one colour are left out. The
folder gets ``SOURCES.json`` (per file: package, version, original path and
the licences its package's copyright file names) and each package's
``copyright`` file, as ``<package>.copyright``.

    python tools/fetch_backgrounds.py --out backgrounds

Needs network access to a Debian mirror (the training machine only; nothing
in cablekit downloads at run time).
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

#: The Debian packages whose wallpapers are used (bookworm): GNOME, MATE and KDE Plasma.
PACKAGES = ("gnome-backgrounds", "mate-backgrounds", "plasma-workspace-wallpapers")
SUFFIXES = (".jpg", ".jpeg", ".png", ".webp")
LONGEST = 2048
#: Images whose grey level varies less than this (std, 8-bit) are plain fills, not photos.
MIN_STD = 12.0


def download(packages: tuple[str, ...], work: Path) -> list[Path]:
    """``apt-get download`` the packages into ``work``; returns the .deb files."""
    subprocess.run(["apt-get", "download", *packages], cwd=work, check=True)
    return sorted(work.glob("*.deb"))


def package_field(deb: Path, name: str) -> str:
    """One control field of a .deb (``Package``, ``Version``)."""
    out = subprocess.run(
        ["dpkg-deb", "--field", str(deb), name], check=True, capture_output=True, text=True
    )
    return out.stdout.strip()


def wallpaper_key(path: Path) -> str:
    """The wallpaper an image file is one size of: Plasma's ``<name>/contents/images*/WxH``
    folder name, else the stem without a ``_WxH`` suffix."""
    parts = path.parts
    if "contents" in parts:
        i = parts.index("contents")
        return f"{parts[i - 1]}-{parts[i + 1]}"
    return re.sub(r"_\d+x\d+$", "", path.stem)


def licences(copyright_text: str) -> list[str]:
    """The licence names a DEP-5 copyright file gives (``License:`` lines)."""
    found = {m.strip() for m in re.findall(r"^License:\s*(.+)$", copyright_text, re.M)}
    return sorted(found) or ["see the copyright file"]


def keep_one_per_wallpaper(root: Path) -> dict[str, Path]:
    """The largest image file of each wallpaper under ``root`` (screenshots left out)."""
    best: dict[str, Path] = {}
    for path in sorted(root.rglob("*")):
        if path.suffix.lower() not in SUFFIXES or path.stem == "screenshot":
            continue
        key = wallpaper_key(path.relative_to(root))
        if key not in best or path.stat().st_size > best[key].stat().st_size:
            best[key] = path
    return best


def write_photo(src: Path, dst: Path) -> bool:
    """Shrink ``src`` to at most :data:`LONGEST` px and write it as JPEG; False if it is not a
    photo (undecodable or almost one colour)."""
    image = cv2.imread(str(src), cv2.IMREAD_COLOR)
    if image is None or float(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY).std()) < MIN_STD:
        return False
    scale = LONGEST / max(image.shape[:2])
    if scale < 1.0:
        image = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    return bool(cv2.imwrite(str(dst), np.ascontiguousarray(image), [cv2.IMWRITE_JPEG_QUALITY, 92]))


def fetch(out: Path, packages: tuple[str, ...] = PACKAGES) -> list[dict]:
    """Fill the new folder ``out`` with the photos and ``SOURCES.json``; returns its rows."""
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for deb in download(packages, work):
            name, version = package_field(deb, "Package"), package_field(deb, "Version")
            root = work / name
            subprocess.run(["dpkg-deb", "-x", str(deb), str(root)], check=True)
            copyright_file = root / "usr/share/doc" / name / "copyright"
            text = copyright_file.read_text(errors="replace") if copyright_file.is_file() else ""
            (out / f"{name}.copyright").write_text(text)
            for key, path in keep_one_per_wallpaper(root / "usr/share").items():
                file = f"{name}__{re.sub(r'[^A-Za-z0-9_.-]', '_', key)}.jpg"
                if write_photo(path, out / file):
                    rows.append(
                        {
                            "file": file,
                            "package": name,
                            "version": version,
                            "original": "/" + str(path.relative_to(root)),
                            "licences": licences(text),
                            "copyright": f"{name}.copyright",
                        }
                    )
    (out / "SOURCES.json").write_text(json.dumps(rows, indent=1) + "\n")
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="new or empty folder")
    args = parser.parse_args()
    if args.out.exists() and (not args.out.is_dir() or any(args.out.iterdir())):
        print(f"{args.out}: exists and is not an empty folder", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    rows = fetch(args.out)
    print(f"wrote {len(rows)} photos of {len({r['package'] for r in rows})} packages to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
