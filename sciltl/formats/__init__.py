"""Model files: ``load_model(path)`` picks the reader from the file's suffix."""
from __future__ import annotations

from pathlib import Path

from sciltl.errors import SciltlError
from sciltl.core.model import Model

SUFFIXES = {".yaml": "yaml", ".yml": "yaml", ".pomdp": "cassandra"}


def load_model(path: str | Path) -> Model:
    """Load a model from ``.yaml``/``.yml`` (the sciltl schema) or ``.POMDP`` (Cassandra).

    Raises SciltlError for a missing or unreadable file, an unknown suffix, or any problem in
    the file (with its location)."""
    p = Path(path)
    kind = SUFFIXES.get(p.suffix.lower())
    if kind is None:
        raise SciltlError(f"{p}: unknown model file type {p.suffix or '(no suffix)'!r}; "
                          "expected .yaml, .yml or .POMDP")
    if not p.exists():
        raise SciltlError(f"{p}: no such model file")
    if p.is_dir():
        raise SciltlError(f"{p}: is a directory, not a model file")
    try:
        if kind == "yaml":
            from sciltl.formats.yaml_model import load_yaml
            return load_yaml(p)
        from sciltl.formats.cassandra import load_cassandra
        return load_cassandra(p)
    except OSError as e:
        raise SciltlError(f"{p}: cannot read model file: {e.strerror or e}") from None


__all__ = ["load_model", "SUFFIXES"]
