"""The set-up's backports source (scripts/apt_backports_source.py) on sample APT
directories in tmp: it takes the mirror URI and keyring from the machine's own Debian
source. The real /etc is never read for sources nor written."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "apt_backports_source.py"
# The set-up runs it with the system python3 (standard library only).
PYTHON = shutil.which("python3", path="/usr/bin:/bin") or sys.executable
KEYRING = "/usr/share/keyrings/debian-archive-keyring.gpg"

DEBIAN_SOURCES = """\
Types: deb
# http://snapshot.debian.org/archive/debian-security/20250520T000000Z
URIs: http://security.debian.org/debian-security
Suites: bookworm-security
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg

Types: deb deb-src
URIs: http://apt-cache.local:3142/debian
Suites: bookworm bookworm-updates
Components: main contrib non-free-firmware
Signed-By: /etc/apt/keyrings/local-mirror.gpg
"""


def _apt_dir(tmp_path: Path, sources_list: str | None = None, debian_sources: str | None = None) -> Path:
    apt = tmp_path / "apt"
    (apt / "sources.list.d").mkdir(parents=True)
    if sources_list is not None:
        (apt / "sources.list").write_text(sources_list)
    if debian_sources is not None:
        (apt / "sources.list.d" / "debian.sources").write_text(debian_sources)
    return apt


def _run(apt: Path, target: Path | None = None) -> subprocess.CompletedProcess[str]:
    cmd = [PYTHON, str(SCRIPT), "--codename", "bookworm", "--apt-dir", str(apt)]
    if target is not None:
        cmd += ["--target", str(target)]
    return subprocess.run(cmd, capture_output=True, text=True, check=True)


def _fields(stanza: str) -> dict[str, str]:
    """The stanza's fields (one-line values), comments left out."""
    pairs = (line.split(":", 1) for line in stanza.splitlines() if line and not line.startswith("#"))
    return {name: value.strip() for name, value in pairs}


def test_deb822_picks_the_release_stanza_not_security(tmp_path: Path) -> None:
    apt = _apt_dir(tmp_path, debian_sources=DEBIAN_SOURCES)
    result = _run(apt)
    assert _fields(result.stdout) == {
        "Types": "deb",
        "URIs": "http://apt-cache.local:3142/debian",
        "Suites": "bookworm-backports",
        "Components": "main",
        "Signed-By": "/etc/apt/keyrings/local-mirror.gpg",
    }
    assert "debian.sources" in result.stdout.splitlines()[0]
    assert result.stderr == ""


def test_deb822_skips_disabled_and_source_only_stanzas(tmp_path: Path) -> None:
    text = """\
# An old mirror, switched off.
Types: deb
URIs: http://old-mirror.example/debian
Suites: bookworm
Components: main
Enabled: no

Types: deb-src
URIs: http://src-only.example/debian
Suites: bookworm
Components: main

types: deb
uris: https://ftp.de.debian.org/debian
suites: bookworm
components: main
"""
    fields = _fields(_run(_apt_dir(tmp_path, debian_sources=text)).stdout)
    assert fields["URIs"] == "https://ftp.de.debian.org/debian"
    # No Signed-By on the machine's entry: none on the backports one (APT's trusted keys).
    assert "Signed-By" not in fields


def test_deb822_keeps_an_inline_key(tmp_path: Path) -> None:
    key = "\n -----BEGIN PGP PUBLIC KEY BLOCK-----\n .\n mQINBGPL0BUBEADmW5NlOCLC\n -----END PGP PUBLIC KEY BLOCK-----"
    text = f"Types: deb\nURIs: http://deb.debian.org/debian\nSuites: bookworm\nComponents: main\nSigned-By:{key}\n"
    stdout = _run(_apt_dir(tmp_path, debian_sources=text)).stdout
    assert stdout.endswith(f"Components: main\nSigned-By:{key}\n")


def test_one_line_with_signed_by_and_other_options(tmp_path: Path) -> None:
    text = f"""\
# deb cdrom:[Debian GNU/Linux 12.5.0 _Bookworm_ - Official amd64 DVD Binary-1]/ bookworm main
deb cdrom:[Debian GNU/Linux 12.5.0 _Bookworm_ - Official amd64 DVD Binary-1]/ bookworm main
# deb http://commented.example/debian bookworm main
deb [arch=amd64 signed-by={KEYRING}] http://mirror.example.org/debian/ bookworm main non-free-firmware  # main archive
deb-src [signed-by={KEYRING}] http://mirror.example.org/debian/ bookworm main
deb [signed-by={KEYRING}] http://security.debian.org/debian-security bookworm-security main
"""
    fields = _fields(_run(_apt_dir(tmp_path, sources_list=text)).stdout)
    assert fields["URIs"] == "http://mirror.example.org/debian/"
    assert fields["Signed-By"] == KEYRING


def test_one_line_without_signed_by_through_a_proxy(tmp_path: Path) -> None:
    text = (
        "deb http://apt-cache.local:3142/debian bookworm main\n"
        "deb http://apt-cache.local:3142/debian bookworm-updates main\n"
    )
    fields = _fields(_run(_apt_dir(tmp_path, sources_list=text)).stdout)
    assert fields["URIs"] == "http://apt-cache.local:3142/debian"
    assert fields["Suites"] == "bookworm-backports"
    assert "Signed-By" not in fields


def test_debian_sources_wins_over_sources_list(tmp_path: Path) -> None:
    apt = _apt_dir(
        tmp_path, sources_list="deb http://other.example/debian bookworm main\n", debian_sources=DEBIAN_SOURCES
    )
    assert _fields(_run(apt).stdout)["URIs"] == "http://apt-cache.local:3142/debian"


def test_a_third_party_bookworm_repository_is_not_taken(tmp_path: Path) -> None:
    # Docker's repository names the suite bookworm too, with the component "stable".
    text = "deb [signed-by=/etc/apt/keyrings/docker.gpg] https://download.docker.com/linux/debian bookworm stable\n"
    result = _run(_apt_dir(tmp_path, sources_list=text))
    assert _fields(result.stdout)["URIs"] == "http://deb.debian.org/debian"


def test_fallback_when_nothing_is_configured_says_so(tmp_path: Path) -> None:
    result = _run(_apt_dir(tmp_path, sources_list="# deb http://deb.debian.org/debian bookworm main\n"))
    assert _fields(result.stdout) == {
        "Types": "deb",
        "URIs": "http://deb.debian.org/debian",
        "Suites": "bookworm-backports",
        "Components": "main",
        "Signed-By": KEYRING,
    }
    assert "no enabled 'deb' entry for bookworm main" in result.stderr
    assert "using http://deb.debian.org/debian" in result.stderr


def test_nothing_written_when_backports_is_configured_elsewhere(tmp_path: Path) -> None:
    apt = _apt_dir(
        tmp_path, debian_sources=DEBIAN_SOURCES.replace("bookworm-updates", "bookworm-updates bookworm-backports")
    )
    result = _run(apt, target=apt / "sources.list.d" / "bookworm-backports.sources")
    assert result.stdout == ""
    assert "already configured in" in result.stderr


def test_the_target_file_itself_does_not_count_as_configured(tmp_path: Path) -> None:
    """A stale file from an earlier set-up (the old hard-coded mirror) is rewritten."""
    apt = _apt_dir(tmp_path, debian_sources=DEBIAN_SOURCES)
    target = apt / "sources.list.d" / "bookworm-backports.sources"
    target.write_text(
        "Types: deb\nURIs: http://deb.debian.org/debian\nSuites: bookworm-backports\n"
        f"Components: main\nSigned-By: {KEYRING}\n"
    )
    assert _fields(_run(apt, target=target).stdout)["URIs"] == "http://apt-cache.local:3142/debian"


@pytest.mark.skipif(shutil.which("apt-get") is None, reason="apt-get is not installed (not a Debian machine)")
def test_apt_reads_the_stanza_as_the_backports_suite_of_the_mirror(tmp_path: Path) -> None:
    """APT itself parses the written file (sources from tmp only, no network)."""
    apt = _apt_dir(tmp_path, debian_sources=DEBIAN_SOURCES)
    stanza = _run(apt).stdout
    check = tmp_path / "check"
    (check / "sources.list.d").mkdir(parents=True)
    (check / "sources.list").write_text("")
    (check / "sources.list.d" / "bookworm-backports.sources").write_text(stanza)
    (check / "lists" / "partial").mkdir(parents=True)
    options = {
        "Dir::Etc::sourcelist": check / "sources.list",
        "Dir::Etc::sourceparts": check / "sources.list.d",
        "Dir::State::Lists": check / "lists",
        "Dir::Cache": check / "cache",
    }
    cmd = ["apt-get", "indextargets", "--no-release-info", "--format", "$(REPO_URI) $(RELEASE) $(COMPONENT)"]
    for name, value in options.items():
        cmd += ["-o", f"{name}={value}"]
    listed = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout.split("\n")
    assert set(filter(None, listed)) == {"http://apt-cache.local:3142/debian/ bookworm-backports main"}
