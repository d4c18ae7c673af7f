"""Validate JSON instances against JSON schemas with Python's `jsonschema`, the reference
implementation (tests/support/json_schema.rs drives it; CI installs it with pip).

stdin: {"schemas": [schema, ...], "instances": [[schema_index, instance], ...]}
stdout: a JSON list, one entry per instance: null when it is valid, else the most relevant
error's message with its JSON path. Exit 3 if a schema is not itself a valid schema.
"""

import json
import sys

import jsonschema
from jsonschema.exceptions import best_match


def main() -> int:
    request = json.load(sys.stdin)
    validators = []
    for k, schema in enumerate(request["schemas"]):
        cls = jsonschema.validators.validator_for(schema)
        try:
            cls.check_schema(schema)
        except jsonschema.exceptions.SchemaError as e:
            print(f"schema {k} is not a valid JSON schema: {e.message}", file=sys.stderr)
            return 3
        validators.append(cls(schema))
    verdicts = []
    for index, instance in request["instances"]:
        error = best_match(validators[index].iter_errors(instance))
        verdicts.append(None if error is None else f"{error.json_path}: {error.message}")
    json.dump(verdicts, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
