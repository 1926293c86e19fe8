"""The import direction of ARCHITECTURE.md, checked by walking every module's imports."""

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LIBRARY = REPO / "photolattice"
CLI = REPO / "cli" / "photolattice_cli"

# layer -> the layers it may import (ARCHITECTURE.md, "Import direction")
ALLOWED = {
    "_shared": set(),
    "elastic": {"_shared"},
    "optics": {"_shared", "elastic"},
    "render": {"_shared", "elastic", "optics"},
    "analysis": {"_shared", "elastic", "optics"},
    "lattice": {"_shared", "elastic"},
    "io": {"_shared"},
    "plot": {"_shared"},
    "compare": {"_shared", "plot"},
}
TOP_LEVEL = {"__init__", "_version"}  # the package root may re-export any layer


def imported_modules(path):
    """Absolute dotted names of everything a module imports (relative imports resolved)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = path.relative_to(path.parents[len(path.relative_to(REPO).parts) - 1]).with_suffix("")
    parts = list(package.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    else:
        parts = parts[:-1]  # the module's own package
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.extend(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = parts[: len(parts) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module
            names.append(module)
            names.extend(f"{module}.{alias.name}" for alias in node.names)
    return names


def library_modules():
    return sorted(LIBRARY.rglob("*.py"))


def layer_of(path):
    rel = path.relative_to(LIBRARY).parts
    return rel[0] if len(rel) > 1 else Path(rel[0]).stem


@pytest.mark.parametrize("path", library_modules(), ids=lambda p: str(p.relative_to(REPO)))
def test_library_imports_follow_the_arrows(path):
    layer = layer_of(path)
    if layer in TOP_LEVEL:
        return
    assert layer in ALLOWED, f"{layer}: a new layer; add it to ARCHITECTURE.md and to ALLOWED"
    for name in imported_modules(path):
        root, _, rest = name.partition(".")
        assert root not in ("click", "photolattice_cli"), f"{path}: the library never imports {root}"
        if root != "photolattice" or not rest:
            continue
        target = rest.split(".")[0]
        if target == layer or target in TOP_LEVEL:
            continue
        assert target in ALLOWED[layer], f"{path}: {layer} may not import {target} (ARCHITECTURE.md)"


@pytest.mark.parametrize("path", sorted(CLI.rglob("*.py")), ids=lambda p: str(p.relative_to(REPO)))
def test_cli_uses_the_public_api_only(path):
    for name in imported_modules(path):
        parts = name.split(".")
        if parts[0] == "photolattice":
            private = [p for p in parts[1:] if p.startswith("_") and p != "__version__"]
            assert not private, f"{path}: imports the private {name}; use the public API"


def test_the_walker_sees_relative_imports():
    names = imported_modules(LIBRARY / "render" / "renderer.py")
    assert "photolattice.elastic" in names and "photolattice._shared.errors" in names
