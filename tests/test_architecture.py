"""The house rules of docs/architecture.md: data flows one way between the packages."""

from __future__ import annotations

import ast
from pathlib import Path

import securezone

ROOT = Path(securezone.__file__).parent
SHARED = {"errors", "units", "progress", "__version__"}
#: what each room may import besides the shared helpers (errors, units, progress)
ALLOWED = {
    "world": set(),
    "fleet": {"world"},
    "observer": {"world"},
    "interval": {"world"},
    "proof": {"world", "observer", "io"},
    "io": {"world", "observer"},
    "viz": {"world", "fleet", "observer", "proof", "io"},
    "mission": {"world", "fleet", "observer", "proof", "interval", "io", "viz"},
    "commands": {"world", "fleet", "observer", "proof", "interval", "io", "viz", "mission"},
}


def _imports(path: Path) -> set[str]:
    rel = path.relative_to(ROOT)
    mod = ["securezone", *rel.with_suffix("").parts]
    is_pkg = mod[-1] == "__init__"
    if is_pkg:
        mod = mod[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = mod if is_pkg else mod[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = base + (node.module.split(".") if node.module else [])
            else:
                target = (node.module or "").split(".")
        elif isinstance(node, ast.Import):
            for a in node.names:
                t = a.name.split(".")
                if t[0] == "securezone" and len(t) > 1:
                    out.add(t[1])
            continue
        else:
            continue
        if target[0] == "securezone" and len(target) > 1:
            out.add(target[1])
    return out


def test_packages_import_only_upstream():
    bad = []
    for room, allowed in ALLOWED.items():
        for f in sorted((ROOT / room).rglob("*.py")):
            extra = _imports(f) - allowed - SHARED - {room}
            if extra:
                bad.append(f"{f.relative_to(ROOT)} imports {sorted(extra)}")
    assert not bad, "\n".join(bad)


def test_every_room_is_a_package():
    for room in ALLOWED:
        assert (ROOT / room / "__init__.py").is_file(), room
