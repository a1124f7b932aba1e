#!/usr/bin/env python3
"""Print a deb822 APT source for ``<codename>-backports`` taken from the machine's own
Debian source, so that a machine behind a local mirror or proxy keeps using it.

Reads ``sources.list.d/debian.sources`` (deb822 stanzas) and then ``sources.list``
(one-line entries) under the APT directory (default ``/etc/apt``). The first enabled
``deb`` entry whose suites contain the release codename itself (``bookworm``, not
``bookworm-security``) and whose components contain ``main`` gives the URIs and the
keyring (``Signed-By``; left out when the entry has none, as APT then uses its trusted
keyrings for both). When no such entry exists, the stanza uses ``http://deb.debian.org/debian``
with the Debian archive keyring, and a message on stderr says so.

When an enabled ``deb`` entry for ``<codename>-backports`` already exists in any source
file other than ``--target``, nothing is printed on stdout (a second source for the same
suite would only make APT warn) and stderr says where it is.

Runs with the system ``python3`` (standard library only) from ``scripts/install_vulkan.sh``::

    python3 scripts/apt_backports_source.py --codename bookworm \\
        --target /etc/apt/sources.list.d/bookworm-backports.sources
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

FALLBACK_URI = "http://deb.debian.org/debian"
FALLBACK_KEYRING = "/usr/share/keyrings/debian-archive-keyring.gpg"


@dataclass(frozen=True)
class Entry:
    """One enabled ``deb`` source: where it was read and what it names."""

    origin: str
    uris: list[str]
    suites: list[str]
    components: list[str]
    signed_by: str | None


def parse_deb822(text: str, origin: str) -> list[Entry]:
    """The enabled ``deb`` entries of a deb822 ``.sources`` file (``Enabled: no`` and
    ``deb-src``-only stanzas are left out). A multi-line ``Signed-By`` (an inline key)
    keeps its continuation lines."""
    entries = []
    for fields in _deb822_stanzas(text):
        if fields.get("enabled", "yes").strip().lower() == "no":
            continue
        if "deb" not in fields.get("types", "").split():
            continue
        entries.append(
            Entry(
                origin=origin,
                uris=fields.get("uris", "").split(),
                suites=fields.get("suites", "").split(),
                components=fields.get("components", "").split(),
                signed_by=fields.get("signed-by") or None,
            )
        )
    return entries


def _deb822_stanzas(text: str) -> list[dict[str, str]]:
    """Field dictionaries (lower-case names) of the stanzas; ``#`` lines are comments."""
    stanzas: list[dict[str, str]] = []
    fields: dict[str, str] = {}
    last: str | None = None
    for line in text.splitlines():
        if line.startswith("#"):
            continue
        if not line.strip():
            if fields:
                stanzas.append(fields)
            fields, last = {}, None
            continue
        if line[0] in " \t" and last is not None:
            fields[last] += "\n" + line
            continue
        name, sep, value = line.partition(":")
        if not sep:
            continue
        last = name.strip().lower()
        fields[last] = value.strip()
    if fields:
        stanzas.append(fields)
    return stanzas


def parse_one_line(text: str, origin: str) -> list[Entry]:
    """The ``deb`` entries of a one-line ``sources.list``: ``deb [options] URI suite
    component...``; ``#`` starts a comment, ``cdrom:`` entries are left out."""
    entries = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        words = line.split()
        if not words or words[0] != "deb":
            continue
        rest = line[len("deb") :].strip()
        options: dict[str, str] = {}
        if rest.startswith("["):
            block, sep, rest = rest[1:].partition("]")
            if not sep:
                continue
            for option in block.split():
                name, _, value = option.partition("=")
                options[name.lower()] = value
        words = rest.split()
        if len(words) < 2 or words[0].startswith("cdrom:"):
            continue
        if options.get("enabled", "yes").lower() == "no":
            continue
        entries.append(
            Entry(
                origin=origin,
                uris=[words[0]],
                suites=[words[1]],
                components=words[2:],
                signed_by=options.get("signed-by") or None,
            )
        )
    return entries


def read_entries(path: Path) -> list[Entry]:
    """The enabled ``deb`` entries of one source file (none when it does not exist)."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return []
    if path.suffix == ".sources":
        return parse_deb822(text, str(path))
    return parse_one_line(text, str(path))


def debian_entry(apt_dir: Path, codename: str) -> Entry | None:
    """The machine's own Debian source for ``codename``: the first enabled ``deb`` entry
    in ``debian.sources``, then ``sources.list``, whose suites hold ``codename`` and whose
    components hold ``main``; None when there is none."""
    for path in (apt_dir / "sources.list.d" / "debian.sources", apt_dir / "sources.list"):
        for entry in read_entries(path):
            if codename in entry.suites and "main" in entry.components and entry.uris:
                return entry
    return None


def existing_backports(apt_dir: Path, codename: str, target: Path | None) -> Entry | None:
    """An enabled ``deb`` entry for ``<codename>-backports`` in any source file except
    ``target``; None when there is none."""
    suite = f"{codename}-backports"
    parts = apt_dir / "sources.list.d"
    paths = [apt_dir / "sources.list"]
    if parts.is_dir():
        paths += sorted(p for p in parts.iterdir() if p.suffix in (".list", ".sources"))
    for path in paths:
        if target is not None and path.resolve() == target.resolve():
            continue
        for entry in read_entries(path):
            if suite in entry.suites:
                return entry
    return None


def backports_stanza(entry: Entry | None, codename: str) -> str:
    """The deb822 stanza for ``<codename>-backports``, main only, from ``entry``'s URIs
    and keyring (the deb.debian.org fallback when ``entry`` is None)."""
    signed_by: str | None
    if entry is None:
        origin, uris, signed_by = "the deb.debian.org fallback", [FALLBACK_URI], FALLBACK_KEYRING
    else:
        origin, uris, signed_by = entry.origin, entry.uris, entry.signed_by
    lines = [
        f"# Written by bt-envtool's scripts/install_vulkan.sh from {origin} ({codename} entry)",
        "Types: deb",
        "URIs: " + " ".join(uris),
        f"Suites: {codename}-backports",
        "Components: main",
    ]
    if signed_by:
        # An inline key (continuation lines) starts on the line after the field name.
        lines.append("Signed-By:" + ("" if signed_by.startswith("\n") else " ") + signed_by)
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--codename", required=True, help="the Debian release codename, e.g. bookworm")
    parser.add_argument("--apt-dir", type=Path, default=Path("/etc/apt"), help="APT's directory (default: /etc/apt)")
    parser.add_argument("--target", type=Path, default=None, help="the file the stanza goes to (not read)")
    args = parser.parse_args(argv)
    prog = "apt_backports_source"

    present = existing_backports(args.apt_dir, args.codename, args.target)
    if present is not None:
        sys.stderr.write(f"{prog}: {args.codename}-backports is already configured in {present.origin}\n")
        return 0
    entry = debian_entry(args.apt_dir, args.codename)
    if entry is None:
        sys.stderr.write(
            f"{prog}: no enabled 'deb' entry for {args.codename} main in {args.apt_dir}/sources.list.d/"
            f"debian.sources or {args.apt_dir}/sources.list; using {FALLBACK_URI}\n"
        )
    sys.stdout.write(backports_stanza(entry, args.codename))
    return 0


if __name__ == "__main__":
    sys.exit(main())
