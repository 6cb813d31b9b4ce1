"""``drake-jump cache info|clear``: the folder of what is computed once per machine."""

from __future__ import annotations

import argparse

from drake_jump.util.cache import ENVIRONMENT, KINDS, Usage, cache_root, clear, describe, versions


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "cache",
        help="show or clear the cache of compiled code and solved starts",
        description="The cache folder ($DRAKE_JUMP_CACHE, default ~/.cache/drake_jump) holds "
        "the fast path's generated modules, numba's compiled code and solved static "
        "starts. Each is keyed by the content of the sources it was made from and by the "
        "libraries' versions, so an edited or upgraded package never uses a stale one; "
        "clearing only frees the space (the next run compiles again, about 10 s).",
    )
    actions = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    info = actions.add_parser("info", help="where the cache is and what it holds")
    info.set_defaults(handler=_info)
    wipe = actions.add_parser("clear", help="remove the cache's folders")
    wipe.set_defaults(handler=_clear)


def _size(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    raise AssertionError  # pragma: no cover


def _rows(usages: list[Usage]) -> list[str]:
    return [
        f"  {u.kind:<12} {u.files:>6} files {_size(u.bytes):>9}  {KINDS[u.kind]}" for u in usages
    ]


def _info(args: argparse.Namespace) -> int:
    usages = describe()
    print(f"cache folder: {cache_root()} (${ENVIRONMENT} to move it)")
    print("\n".join(_rows(usages)))
    total = sum(u.bytes for u in usages)
    print(f"  {'total':<12} {sum(u.files for u in usages):>6} files {_size(total):>9}")
    print(f"keys include: {versions()}")
    return 0


def _clear(args: argparse.Namespace) -> int:
    removed = clear()
    total = sum(u.bytes for u in removed)
    files = sum(u.files for u in removed)
    print(f"removed {files} files ({_size(total)}) from {cache_root()}")
    return 0
