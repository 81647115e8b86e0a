"""The files that pass between the parts, defined once.

``stimuli``, ``experiment`` and ``analysis`` do not import each other; each imports
``formats``. ``formats`` imports nothing heavier than numpy and the standard library
(plus orjson, jsonschema and tomlkit).

Layout (one module per file or per helper kind):

- ``errors``      -- ``FormatError``: a one-line message naming the file and the place.
- ``files``       -- ``sha256_file`` / ``sha256_bytes``, ``write_atomic`` (fsyncs the file
  and its folder), ``append_synced``, ``write_json`` / ``dumps_json`` (orjson, numpy aware).
- ``options``     -- ``check_option``: the one "expected one of ..." check.
- ``locks``       -- ``FolderLock``: one writer per folder across processes (flock), with
  the holder's host, PID and start time.
- ``signals``     -- the one guard that holds SIGINT/SIGTERM/SIGHUP during critical writes.
- ``cells``       -- CSV text cells escaped against spreadsheet formulas, CSV rows as bytes.
- ``observer``    -- the simulated observer's spec and its Weibull function.
- ``ids``         -- participant IDs that can name a folder on every lab computer.
- ``conditions``  -- condition names and their features (the paper's none/run/kick/both).
- ``study``       -- the ``Study`` type, ``paper_study()``, ``Study.from_manifest``,
  reading and checking study.toml, writing it with tomlkit.
- ``manifest``    -- manifest.json: keys, JSON Schema, reader and validator.
- ``trials``      -- trials.csv: columns and types, reader and checks.
- ``frames``      -- frames.csv: columns.
- ``session``     -- session.json: keys, JSON Schema.
- ``results``     -- results.json: keys.
"""
