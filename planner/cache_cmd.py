"""``preimpact cache info|clear``: where the compiled-code cache is, what it holds; remove it.

See :mod:`dynamics.codegen` for the cache's layout (``NAME.so`` + ``NAME.so.json``
manifest with checksum and versions) and how it heals.
"""

from __future__ import annotations

from dynamics import codegen


def add_arguments(p) -> None:
    p.add_argument("action", choices=("info", "clear"),
                   help="info: location, entries, sizes, versions; clear: remove every entry")


def _size(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} B"


def run(args) -> int:
    where, origin = codegen.configured_cache_dir()
    d = codegen.cache_dir()
    if args.action == "clear":
        n, freed = codegen.clear(d)
        print(f"preimpact cache: removed {n} files ({_size(freed)}) from {d}")
        return 0
    v = codegen.versions()
    es = codegen.entries(d)
    print(f"cache: {d}" + (f" (from {origin})" if where == d else f" (temporary; configured: {where or origin})"))
    print(f"this process: CasADi {v['casadi']}, compiler {v['compiler'] or 'none found'}"
          + (f" ({v['compiler_version']})" if v["compiler_version"] else ""))
    print(f"{len(es)} entries, {_size(sum(e['size'] for e in es))}")
    for e in es:
        state = "ok" if e["problem"] is None else f"DAMAGED: {e['problem']} (rebuilt on next use)"
        print(f"  {e['name']:<48} {_size(e['size']):>10}  CasADi {e['casadi'] or '?'}  {e['flags'] or ''}  "
              f"{e['created'] or ''}  {state}")
    parts = sorted(d.glob("*.part"))
    if parts:
        print(f"{len(parts)} partial files (*.part) of interrupted builds; 'preimpact cache clear' removes them")
    return 0
