"""The JSON Schemas of manifest.json and session.json, and their one loader."""
from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

FOLDER = Path(__file__).parent


@lru_cache(maxsize=None)
def validator(name: str):
    """The jsonschema validator of ``schemas/<name>`` (checked once, then cached)."""
    import jsonschema
    schema = json.loads((FOLDER / name).read_text(encoding="utf-8"))
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    return cls(schema)
