"""Model files from text: where a model given as text (SymPy, Pfaffian,
unpickled) lives on disk so that the Rust loader reads it like any other
model file."""

from __future__ import annotations

import hashlib
import os
import tempfile

__all__ = ["materialize", "model_dir"]


def model_dir() -> str:
    """The directory of materialized model files (``$NONHOLONOMIC_MODEL_DIR``,
    else a per-user folder in the system's temporary directory)."""
    d = os.environ.get("NONHOLONOMIC_MODEL_DIR")
    if not d:
        uid = os.getuid() if hasattr(os, "getuid") else "user"
        d = os.path.join(tempfile.gettempdir(), f"nonholonomic-models-{uid}")
    os.makedirs(d, exist_ok=True)
    return d


def materialize(text: str, name: str) -> str:
    """Write model-file ``text`` once under a content-addressed name and
    return its path (the same text always gives the same path)."""
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]
    safe = "".join(c if c.isalnum() or c in "-_" else "-" for c in name) or "model"
    path = os.path.join(model_dir(), f"{safe}-{digest}.toml")
    try:
        with open(path, encoding="utf-8") as f:
            if f.read() == text:
                return path
    except OSError:
        pass
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(tmp, path)
    return path
