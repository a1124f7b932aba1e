"""Starting Ray for a batch: a local instance on loopback only, or an existing cluster.

Local (no address): ``ray.init(address="local", num_cpus=N, include_dashboard=False)``
(``local``: always a new instance, never a cluster ``ray start`` left on this machine,
which ``ray.init()`` would otherwise join) with usage
statistics off (``RAY_USAGE_STATS_ENABLED=0``) and Ray's single-machine mode
(``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, the switch Ray itself uses on macOS and
Windows): the node's address is 127.0.0.1, so every Ray process listens on loopback only
and nothing is reachable from other machines. Both variables must be set before ``ray``
is imported, which is why this module imports it lazily.

Cluster (``--address HOST:PORT``, ``auto`` or ``ray://HOST:PORT``): the address is
checked with a plain TCP connection first (Ray itself retries a dead address for minutes),
then passed to ``ray.init(address=...)`` unchanged. Ray 2.60 clusters use token
authentication: the driver needs the cluster's token (``~/.ray/auth_token``).
"""

from __future__ import annotations

import logging
import os
import socket
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from types import ModuleType
from typing import Any

from bt_envtool.errors import UserInputError

_log = logging.getLogger(__name__)

PROBE_TIMEOUT_S = 5.0
DEFAULT_CLIENT_PORT = 10001  # Ray Client (ray://) listens here unless told otherwise
_LOCAL_ONLY_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


@dataclass(frozen=True)
class RaySession:
    """A Ray connection for a batch.

    Attributes:
        ray: the imported ``ray`` module.
        owned: this session started it (and shuts it down at the end); False when Ray was
            already initialised by the caller (a notebook, a test fixture).
        cpus: the CPUs the cluster offers (the default concurrency).
    """

    ray: ModuleType
    owned: bool
    cpus: int

    def shutdown(self) -> None:
        if self.owned and self.ray.is_initialized():
            self.ray.shutdown()


def import_ray(local: bool) -> ModuleType:
    """``ray``, imported with usage statistics off and, for a local instance, loopback only.

    Ray reads its single-machine switch once, at import; it is set for that moment only, so
    that processes this one starts later do not inherit it.
    """
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    if local and "ray" not in sys.modules:
        saved = os.environ.get(_LOCAL_ONLY_ENV)
        os.environ[_LOCAL_ONLY_ENV] = "0"
        try:
            import ray
        finally:
            if saved is None:
                del os.environ[_LOCAL_ONLY_ENV]
            else:
                os.environ[_LOCAL_ONLY_ENV] = saved
    import ray
    from ray._private import ray_constants

    if local and ray_constants.ENABLE_RAY_CLUSTER:
        _log.warning("ray was imported before bt_envtool made it loopback-only: its ports may listen on all interfaces")
    if not local and not ray_constants.ENABLE_RAY_CLUSTER:
        raise UserInputError(
            f"Ray is in single-machine mode in this process (a local batch ran here, or {_LOCAL_ONLY_ENV}=0) "
            "and cannot join a cluster; run the batch from a new process"
        )
    return ray


def _cluster_cpus(ray: ModuleType) -> int:
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def _probe_target(address: str) -> tuple[str, int] | None:
    """The HOST, PORT to try for ``address`` (None for ``auto``: Ray finds it itself)."""
    if address == "auto":
        from ray._private.services import canonicalize_bootstrap_address_or_die

        try:
            address = canonicalize_bootstrap_address_or_die("auto")
        except ConnectionError as exc:
            raise UserInputError(f"--address auto: {_first_line(exc)}") from None
    default_port = None
    if address.startswith("ray://"):
        address, default_port = address[len("ray://") :], DEFAULT_CLIENT_PORT
    host, sep, port_text = address.rpartition(":")
    if not sep:
        host, port_text = address, str(default_port) if default_port else ""
    host = host.strip("[]")
    if not host or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise UserInputError(f"--address {address!r} must look like HOST:PORT (e.g. 10.0.0.5:6379) or auto")
    return host, int(port_text)


def check_reachable(address: str, timeout_s: float = PROBE_TIMEOUT_S) -> None:
    """A TCP connection to the cluster's head succeeds within ``timeout_s`` [s], or one
    sentence as :class:`UserInputError`."""
    target = _probe_target(address)
    if target is None:
        return
    host, port = target
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise UserInputError(
            f"cannot reach a Ray cluster at {host}:{port} ({reason}); start one with `ray start --head` "
            "or check --address"
        ) from None


class _Captured:
    """What was written to file descriptor 2 (text, decoded leniently)."""

    def __init__(self) -> None:
        self.text = ""

    def getvalue(self) -> str:
        return self.text


@contextmanager
def _native_stderr_captured() -> Iterator[_Captured]:
    """Send file descriptor 2 to a temporary file meanwhile: Ray's C++ client logs a
    warning a second straight to it for the 20 s it tries an address that is no Ray head
    (or that refuses its token), which would bury the one sentence bad input gets."""
    captured = _Captured()
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            captured.text = sink.read().decode(errors="replace")


def _join_failure(address: str, exc: BaseException, native_log: str) -> str:
    """One sentence for a cluster that could not be joined, with the likely fix."""
    sentence = f"cannot join the Ray cluster at {address}: {_first_line(exc)}"
    if "InvalidAuthToken" in native_log or "Unauthenticated" in native_log:
        mode = os.environ.get("RAY_AUTH_MODE")
        fix = (
            "set RAY_AUTH_MODE=token (Ray sends its token to an explicit address only then)"
            if mode is None
            else "copy the head's ~/.ray/auth_token to this machine"
        )
        sentence += f" (the cluster refused this machine's authentication token: {fix})"
    return sentence


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def start_ray(address: str | None, num_cpus: int) -> RaySession:
    """Connect to Ray for a batch: the caller's session if Ray is already initialised, else
    a new local instance with ``num_cpus`` CPUs (``address`` None), else the cluster at
    ``address``.

    Raises:
        UserInputError: the cluster cannot be reached or refuses the connection.
    """
    ray = import_ray(local=address is None)
    if ray.is_initialized():
        _log.info("using the Ray session this process already has")
        return RaySession(ray, owned=False, cpus=_cluster_cpus(ray))
    init_args: dict[str, Any] = {"log_to_driver": False, "logging_level": logging.WARNING}
    if address is None:
        ray.init(address="local", num_cpus=num_cpus, include_dashboard=False, **init_args)
        return RaySession(ray, owned=True, cpus=num_cpus)
    check_reachable(address)
    with _native_stderr_captured() as captured:
        try:
            ray.init(address=address, **init_args)
            failure = None
        except Exception as exc:  # Ray raises ConnectionError, RuntimeError, AuthenticationError, ...
            _log.debug("ray.init(address=%r) failed", address, exc_info=True)
            failure = exc
    if failure is not None:
        raise UserInputError(_join_failure(address, failure, captured.getvalue()))
    _log.debug("ray.init(address=%r) said: %s", address, captured.getvalue())
    return RaySession(ray, owned=True, cpus=_cluster_cpus(ray))
