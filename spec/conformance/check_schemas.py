#!/usr/bin/env python3
"""Checks every golden JSON output against spec/schemas (validate.schema.json, info.schema.json)."""
import json
import pathlib
import sys

import jsonschema

here = pathlib.Path(__file__).resolve().parent
schemas = here.parent / "schemas"
validate_schema = json.loads((schemas / "validate.schema.json").read_text())
info_schema = json.loads((schemas / "info.schema.json").read_text())
failures = 0
count = 0
for path in sorted((here / "golden").glob("*.json")):
    schema = info_schema if path.name.endswith(".info.json") else validate_schema
    try:
        jsonschema.validate(json.loads(path.read_text()), schema)
        count += 1
    except (jsonschema.ValidationError, json.JSONDecodeError) as e:
        print(f"FAIL {path.name}: {e}")
        failures += 1
print(f"{count} golden JSON files match the schemas, {failures} do not")
sys.exit(1 if failures else 0)
