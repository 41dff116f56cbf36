"""A free local port for a test peer or a tool's process to bind (the harnesses of
tools/faults, tools/sitl and the daemon's tests)."""
import socket


def free_port(kind: str = "udp") -> int:
    """A port on 127.0.0.1 that nothing holds now, for a "udp" or "tcp" socket. (Another
    process may take it before the caller binds it: bind soon.)"""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM if kind == "udp" else socket.SOCK_STREAM)
    try:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
    finally:
        s.close()
