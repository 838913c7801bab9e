#!/usr/bin/env python3
"""One clock for the shell: nothing under src/ reads the OS clock except through dgui_rt::time.

Fails (exit 1), naming file:line, on `Instant::now()`, `SystemTime::now()` (any path or
alias: `std::time::Instant::now()`, `StdInstant::now()`, `tokio::time::Instant::now()`) and
on importing `std::time::Instant` / `SystemTime` / `UNIX_EPOCH` or `tokio::time::Instant`
(an aliased import is how the OS clock would come back in under another name), outside the
allow-list below. `dgui_rt::time::Instant` has no `now()`, so any `…Instant::now(` is the OS.

usage: tools/check-time.py [SRC_DIR]   (default: src)
"""

import re
import sys
from pathlib import Path

# Path prefixes relative to the crate root, each with the reason it may read the OS clock.
ALLOW = {
    "src/sim/ycb/virtual_session.rs": "per-stage stopwatches of this process at ns resolution (µs would round away a 4 µs robot step)",
    "src/sim/glasses/lockstep.rs": "per-stage stopwatches of this process at ns resolution",
    "src/bench/core.rs": "times one executive tick of this process at ns resolution",
    "src/bench/gaze.rs": "parse/demux throughput of this process at ns resolution",
    "src/bench/gaze_neon.rs": "RTP parse/depacketize throughput of this process at ns resolution",
    "src/bench/vision.rs": "render/detect wall time of this process beside its CPU time",
}

PATTERNS = [
    (re.compile(r"\b\w*(Instant|SystemTime|WallClock|Timer)\s*::\s*now\s*\("), "reads the OS clock"),
    (re.compile(r"\b(std|tokio)\s*::\s*time\s*::\s*(Instant|SystemTime|UNIX_EPOCH)\b"), "names the OS clock"),
    (
        re.compile(r"\b(std|tokio)\s*::\s*time\s*::\s*\{[^}]*\b(Instant|SystemTime|UNIX_EPOCH)\b[^}]*\}", re.S),
        "imports the OS clock",
    ),
]


def strip_comments(text: str) -> str:
    """Blank out // comments (keeping line numbers) so prose may name what code must not."""
    out = []
    for line in text.split("\n"):
        i = line.find("//")
        out.append(line if i < 0 else line[:i])
    return "\n".join(out)


def main() -> int:
    src = Path(sys.argv[1] if len(sys.argv) > 1 else "src")
    root = src.parent
    bad = []
    for f in sorted(src.rglob("*.rs")):
        rel = f.relative_to(root).as_posix()
        if any(rel.startswith(a) for a in ALLOW):
            continue
        text = strip_comments(f.read_text(encoding="utf-8"))
        seen = set()
        for pat, why in PATTERNS:
            for m in pat.finditer(text):
                line = text.count("\n", 0, m.start()) + 1
                if line not in seen:
                    seen.add(line)
                    bad.append((rel, line, why, m.group(0).split("\n")[0].strip()))
    for rel, line, why, what in sorted(bad):
        print(f"{rel}:{line}: {why} ({what}); read time through dgui_rt::time (a Clock)", file=sys.stderr)
    if bad:
        print(
            f"error: {len(bad)} OS clock read(s) outside rt::time; see the allow-list in {sys.argv[0]}",
            file=sys.stderr,
        )
        return 1
    print(f"time: {src} reads the clock only through dgui_rt::time ({len(ALLOW)} allow-listed paths)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
