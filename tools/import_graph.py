"""List the imports that break the layer order of the design (``DESIGN.md``, "Layout").

A module may import only modules of its own layer or of the layers above it in
:data:`LAYERS` (the order of the design's layout, top = most basic). ``sim`` and
``evaluate`` may use everything above them; ``errors`` and the package's own
``__init__`` (the version and the error classes) sit above everything. Every ``import`` statement of the
package counts, also the ones inside functions (a lazy import is still a
dependency).

``grasp``, ``detect`` and ``multiview`` are one layer (the three consumers of
segmentations and images, "grasp / detect / multiview" of issue 15; the design
lists them one per line). ``--strict`` splits them in the design's listing
order (grasp, detect, multiview) and shows the arrows that this adds.

Run ``python tools/import_graph.py [--strict] [PACKAGE_DIR]``; it prints one line
per back arrow and their count, and exits 1 when there is one.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

#: Layers, most basic first: a module may import its own layer and those before it.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors", "__init__", "executor", "lazy", "limits"),
    ("camera", "depth_registration"),
    ("sequence", "action_detection"),
    ("io",),
    ("flow",),
    ("interactive",),
    ("grasp", "detect", "multiview"),
    ("sim", "evaluate", "segment", "replay"),
    ("explore", "train"),
    ("viz",),
    ("commands", "cli", "__main__"),
)


def strict_layers() -> tuple[tuple[str, ...], ...]:
    """:data:`LAYERS` with every name of the grasp / detect / multiview layer on its own."""
    out: list[tuple[str, ...]] = []
    for names in LAYERS:
        out += [(n,) for n in names] if "grasp" in names else [names]
    return tuple(out)


def layer_of(module: str, layers: tuple[tuple[str, ...], ...] = LAYERS) -> int | None:
    """Layer index of a dotted module name inside ``cablekit`` (None for other packages)."""
    parts = module.split(".")
    if parts[0] != "cablekit":
        return None
    top = parts[1] if len(parts) > 1 else "__init__"
    for i, names in enumerate(layers):
        if top in names:
            return i
    raise SystemExit(f"import_graph: cablekit.{top} is in no layer of LAYERS")


def module_name(path: Path, root: Path) -> str:
    """Dotted name of a source file below the package's parent folder."""
    rel = path.relative_to(root.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__" and len(parts) > 1:
        parts = parts[:-1] if len(parts) > 2 else [parts[0], "__init__"]
    return ".".join(parts)


def imported_modules(path: Path, name: str) -> list[tuple[int, str]]:
    """``(line, module)`` of every import of a source file, relative imports resolved."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = name.split(".")[:-1] if path.name != "__init__.py" else name.split(".")
    if package[-1:] == ["__init__"]:
        package = package[:-1]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append((node.lineno, mod))
    return out


def back_arrows(root: Path, layers: tuple[tuple[str, ...], ...] = LAYERS) -> list[str]:
    """One line per import from a module to a module of a later layer."""
    lines = []
    for path in sorted(root.rglob("*.py")):
        name = module_name(path, root)
        own = layer_of(name, layers)
        for lineno, mod in imported_modules(path, name):
            other = layer_of(mod, layers)
            if other is not None and own is not None and other > own:
                lines.append(f"{path.relative_to(root.parent)}:{lineno}: {name} -> {mod}")
    return lines


def main(argv: list[str]) -> int:
    strict = "--strict" in argv
    argv = [a for a in argv if a != "--strict"]
    root = Path(argv[0]) if argv else Path(__file__).resolve().parent.parent / "cablekit"
    arrows = back_arrows(root, strict_layers() if strict else LAYERS)
    for line in arrows:
        print(line)
    print(f"back arrows: {len(arrows)}")
    return 1 if arrows else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
