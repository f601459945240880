"""``python -m codegen {generate,verify,check} [--out DIR]``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import generate, verify

DEFAULT_OUT = Path(__file__).resolve().parent.parent / "generated"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m codegen", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    gen = sub.add_parser("generate", help="write the generated kernels")
    gen.add_argument("--out", type=Path, default=DEFAULT_OUT)
    sub.add_parser("verify", help="run the symbolic verification")
    chk = sub.add_parser("check", help="fail if generated/ differs from a fresh rendering")
    chk.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)

    if args.command == "generate":
        for path in generate.write(args.out):
            print(f"wrote {path}")
        return 0
    if args.command == "verify":
        checks = verify.run_all()
        for c in checks:
            print(f"{'PASS' if c.passed else 'FAIL'}  {c.name}: {c.detail}")
        return 0 if all(c.passed for c in checks) else 1
    stale = generate.stale_files(args.out)
    if stale:
        print(f"generated/ is stale: {', '.join(stale)} differ; run `make generate`",
              file=sys.stderr)
        return 1
    print(f"generated/ is up to date ({len(generate.FILES)} files)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
