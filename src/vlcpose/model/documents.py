"""Reading the small text files vlcpose takes (site maps, camera calibrations) as JSON or YAML.

Each reader raises its own error class (`error`), naming the file by `what` and its path.
"""

import json
from pathlib import Path


def read_text(path: Path, error: type[Exception], what: str) -> str:
    """The UTF-8 text of the file `path`; `error` when it is missing or not text."""
    if not path.is_file():
        raise error(f"{what} {str(path)!r} does not exist")
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{what} {str(path)!r} cannot be read as UTF-8 text: {exc}") from exc


def parse_yaml_or_json(text: str, path: Path, error: type[Exception], what: str):
    """The value `text` holds: JSON for a `.json` file, else YAML (PyYAML's safe loader, which
    builds only plain lists, maps, strings and numbers)."""
    if path.suffix.lower() == ".json":
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise error(f"{what} {str(path)!r} is not valid JSON: {exc}") from exc
    import yaml  # here rather than at the top, as OpenCV is: only reading such a file needs it

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise error(f"{what} {str(path)!r} is not valid YAML: {_yaml_problem(exc)}") from exc


def _yaml_problem(exc) -> str:
    """PyYAML's error on one line (its own message spans several), with the line and column."""
    mark, problem = getattr(exc, "problem_mark", None), getattr(exc, "problem", None) or exc
    where = "" if mark is None else f"line {mark.line + 1}, column {mark.column + 1}: "
    return where + " ".join(str(problem).split())
