"""Where a URL's traffic goes: is its host this machine, and would an environment proxy
carry it? Shared by the VLM clients (exorun.interpret) and the tracking check
(exorun.tracking), which must not import each other; stdlib only, so it is cheap to import.
"""

from __future__ import annotations

import ipaddress
from urllib.parse import urlsplit


def is_loopback_host(host: str | None) -> bool:
    """`localhost` or a loopback address (127.0.0.0/8, ::1). Anything else — other names,
    0.0.0.0, IPv4-mapped forms — counts as remote: a wrong "local" would leak data."""
    if not host:
        return False
    host = host.lower().removesuffix(".")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def is_loopback(url: str) -> bool:
    """The URL's host is this machine."""
    return is_loopback_host(urlsplit(url).hostname)


def env_proxy(url: str) -> str | None:
    """The proxy that a client honouring the environment (httpx with trust_env, requests —
    which MLflow uses) would send `url` through: `<scheme>_proxy` or `all_proxy`, either
    case, unless `no_proxy` exempts the host. None when the request would go direct."""
    import urllib.request  # here: http.client and email cost the front door's config check 25 ms

    parts = urlsplit(url)
    if not parts.hostname:
        return None
    proxies = urllib.request.getproxies_environment()
    proxy = proxies.get(parts.scheme.lower()) or proxies.get("all")
    if not proxy or urllib.request.proxy_bypass_environment(parts.hostname, proxies):
        return None
    return proxy


def display(url: str) -> str:
    """The URL without user:password, for messages (a tracking URI may carry credentials)."""
    parts = urlsplit(url)
    if parts.username is None and parts.password is None:
        return url
    host = parts.netloc.rsplit("@", 1)[1]
    return parts._replace(netloc=f"***@{host}").geturl()
