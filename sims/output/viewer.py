"""Whether a Rerun viewer listens at a gRPC URL, asked with a plain TCP connection before Rerun is given it.

Rerun's ``GrpcSink`` retries an address where nothing listens without a word and without end, and while it
does, the flight cannot be interrupted with Ctrl-C; a socket connection with a timeout answers in seconds.
No Rerun import: the check runs before the flight's heavy imports.
"""

from __future__ import annotations

import socket
from urllib.parse import urlsplit

__all__ = ["DEFAULT_PORT", "ViewerUnreachable", "check_viewer", "viewer_endpoint"]

#: The gRPC port of ``rerun --serve-web`` and of a native viewer, when a URL names none.
DEFAULT_PORT = 9876


class ViewerUnreachable(ConnectionError):
    """Nothing accepts a connection at a Rerun URL's host and port."""


def viewer_endpoint(url: str) -> tuple[str, int]:
    """(host, port) of a Rerun URL (``rerun+http://127.0.0.1:9876/proxy``, ``rerun://host``); ``ValueError`` if
    it names no host or an impossible port."""
    parts = urlsplit(url.removeprefix("rerun+"))
    try:
        port = parts.port
    except ValueError:
        raise ValueError(f"{url!r} names no valid port") from None
    if not parts.hostname:
        raise ValueError(f"{url!r} names no host")
    return parts.hostname, port if port is not None else DEFAULT_PORT


def check_viewer(url: str, *, timeout_s: float = 3.0) -> None:
    """Opens and closes a TCP connection to ``url``'s host and port within ``timeout_s`` seconds.

    Raises:
      ViewerUnreachable: the connection was refused, timed out or the host is unknown; the message names
        the host and port and why.
      ValueError: the URL names no host or port (``viewer_endpoint``).
    """
    host, port = viewer_endpoint(url)
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except ConnectionRefusedError:
        raise ViewerUnreachable(f"no Rerun viewer answers at {host}:{port} (connection refused)") from None
    except TimeoutError:
        raise ViewerUnreachable(f"no Rerun viewer answers at {host}:{port} (no answer within {timeout_s:g} s)") \
            from None
    except OSError as error:  # an unknown host, an unreachable network
        reason = error.strerror or type(error).__name__
        raise ViewerUnreachable(f"no Rerun viewer answers at {host}:{port} ({reason})") from None
