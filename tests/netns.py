"""Network namespaces for tests: deploy/netns.py's Netns, skipped where not root.

Every test that sends network traffic creates its own namespace; nothing is ever sent on the
host's interfaces. See deploy/netns.py for the usage.
"""

from __future__ import annotations

import os

import pytest

from verifsa.deploy.netns import URL, Netns as _Netns

__all__ = ["URL", "Netns", "require_root"]


def require_root() -> None:
    if os.geteuid() != 0:
        pytest.skip("needs root to create a network namespace (ip netns add)")


class Netns(_Netns):
    def __init__(self, tag: str = "t") -> None:
        super().__init__(tag)

    def __enter__(self) -> "Netns":
        require_root()
        super().__enter__()
        return self
