"""Validate a Compose file with the real Compose binary shipped by the compose-go package.

The package's Python wrapper always exits 0, so call the binary itself and fail loudly:
``python -m crowdplatform.compose_check docker-compose.yml``.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def compose_binary() -> Path:
    import compose  # the compose-go distribution's package

    binary = Path(compose.__file__).with_name("docker-compose")
    if not binary.exists():
        raise SystemExit(f"compose binary not found next to {compose.__file__}")
    return binary


def validate(path: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(  # noqa: S603 - fixed binary, file path argument
        [str(compose_binary()), "-f", path, "config", "--quiet"],
        capture_output=True,
        text=True,
        check=False,
    )


def main(argv: list[str]) -> int:
    path = argv[1] if len(argv) > 1 else "docker-compose.yml"
    result = validate(path)
    if result.returncode != 0:
        sys.stderr.write(result.stderr or result.stdout)
        sys.stderr.write(f"\n{path}: INVALID (compose exit {result.returncode})\n")
        return 1
    print(f"{path}: valid")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
