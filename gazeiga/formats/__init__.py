"""Every file format gazeiga reads or writes, each with its round-trip test: scene TOML, genome JSON,
BVH, gaze curves CSV, ballot CSV."""


def shown(value, limit: int = 24) -> str:
    """A value quoted for a message, cut after `limit` characters if long (a 5000-digit number, a
    pasted essay): `'9999'... (5000 characters)`."""
    text = value if isinstance(value, str) else repr(value)
    if len(text) <= limit:
        return repr(value)
    head = repr(text[:limit]) if isinstance(value, str) else text[:limit]
    return f"{head}... ({len(text)} characters)"
