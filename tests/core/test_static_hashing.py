"""Production static files: hashed names, and ES-module imports point at the hashed files."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_collectstatic_rewrites_module_imports_to_hashed_names(tmp_path):
    env = {
        **{k: v for k, v in os.environ.items() if not k.startswith("DJANGO_")},
        "DJANGO_ENV": "production",
        "DJANGO_SECRET_KEY": "test-" + "k9Xw2Lq7Zr" * 6,
        "DJANGO_ALLOWED_HOSTS": "a.org",
        "REDIS_URL": os.environ.get("REDIS_URL", "redis://127.0.0.1:6379/15"),
        "STATIC_ROOT": str(tmp_path),
    }
    subprocess.run(
        [sys.executable, "manage.py", "collectstatic", "--noinput", "-v0"],
        cwd=ROOT,
        env=env,
        check=True,
        capture_output=True,
        timeout=300,
    )
    game = tmp_path / "tilegame"
    (play,) = [p for p in game.glob("play.*.js") if re.fullmatch(r"play\.[0-9a-f]{12}\.js", p.name)]
    imports = re.findall(r'from "\./(canvas[^"]*)"', play.read_text())
    assert imports and all(re.fullmatch(r"canvas\.[0-9a-f]{12}\.js", name) for name in imports)
    assert all((game / name).exists() for name in imports)
