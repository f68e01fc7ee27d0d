"""Copy the real cases of some sources out of ../shared/realdata into a folder the GPU machine can be given
(`carry`), laid out as realdata is (cases.json with only those cases, their images and clouds, the sources'
licence files), so that `bench_accuracy.py real --realdata FOLDER` runs there. The folder stays out of git and
out of the package.

    python benchmarks/device/pack_real.py hku-mlcc .device-real
"""
from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

REALDATA = Path(__file__).resolve().parents[3] / "shared" / "realdata"  # as benchmarks/realcases.py's


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sources", help="comma-separated sources, e.g. hku-mlcc")
    ap.add_argument("out", type=Path)
    ap.add_argument("--realdata", type=Path, default=REALDATA)
    args = ap.parse_args()
    wanted = set(args.sources.split(","))
    index = json.loads((args.realdata / "cases.json").read_text())
    cases = [c for c in index["cases"] if c["source"] in wanted]
    if not cases:
        raise SystemExit(f"{args.realdata / 'cases.json'}: no cases of {args.sources}")
    shutil.rmtree(args.out, ignore_errors=True)
    files = {c[k] for c in cases for k in ("image", "cloud")}
    files |= {str(p.relative_to(args.realdata)) for s in wanted for p in (args.realdata / s).glob("LICENSE*")}
    for name in sorted(files):
        (args.out / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(args.realdata / name, args.out / name)
    (args.out / "cases.json").write_text(json.dumps({**index, "cases": cases}, indent=1))
    size = sum(p.stat().st_size for p in args.out.rglob("*") if p.is_file())
    print(f"{args.out}: {len(cases)} cases, {len(files)} files, {size / 2**20:.1f} MiB")


if __name__ == "__main__":
    main()
