"""What every benchmark script does at the end: print its report and optionally save the figures."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable


def finish(result: dict[str, Any], report: Callable[[dict[str, Any]], str], json_path: str | None) -> int:
    """Print ``report(result)``; write ``result`` as JSON to ``json_path`` when given. Returns exit code 0."""
    print(report(result))
    if json_path:
        Path(json_path).write_text(json.dumps(result, indent=1))
    return 0
