#!/usr/bin/env python3
"""Usage: schema_check.py SCHEMA DOC...  Validates each JSON document against
a JSON Schema (draft 2020-12) with python3-jsonschema; exit 1 on the first
invalid document, printing why."""
import json, sys

try:
    import jsonschema
except ImportError:
    sys.exit("python3-jsonschema is needed (apt-get install python3-jsonschema)")

schema = json.load(open(sys.argv[1]))
jsonschema.Draft202012Validator.check_schema(schema)
validator = jsonschema.Draft202012Validator(schema)
for doc in sys.argv[2:]:
    errors = sorted(validator.iter_errors(json.load(open(doc))), key=lambda e: list(e.path))
    if errors:
        for e in errors[:5]:
            print(f"{doc}: {'/'.join(map(str, e.path))}: {e.message}")
        sys.exit(1)
