"""Write the library as it was at an earlier commit into a folder the GPU machine can be given (`carry`), so that
gpu_real.sh times that library beside the working tree's in the same call (BASELINE=FOLDER): each .py file of the
packages (pyproject.toml's package-dir) that differs from the commit, at the commit, laid out as the installed
package, and in removed.txt the package files the commit did not have.

    python benchmarks/device/pack_baseline.py 28ec5f4 .device-baseline
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def git(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True)


def installed_path(path: str, package_dirs: dict[str, str]) -> str:
    """Where the repository file `path` lies in the installed package (the deepest package-dir holding it)."""
    package, folder = max(((p, d) for p, d in package_dirs.items() if path.startswith(d.rstrip("/") + "/")),
                          key=lambda pd: len(pd[1]))
    return package.replace(".", "/") + "/" + path[len(folder.rstrip("/")) + 1:]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("commit")
    ap.add_argument("out", type=Path)
    args = ap.parse_args()
    if git("rev-parse", "--verify", "--quiet", args.commit + "^{commit}").returncode != 0:
        raise SystemExit(f"{ROOT}: {args.commit!r} is not a commit of this repository")
    package_dirs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    changed = git("diff", "--name-only", args.commit, "--", *package_dirs.values()).stdout.split()
    tracked_now = set(git("ls-files", "--", *package_dirs.values()).stdout.split())
    shutil.rmtree(args.out, ignore_errors=True)
    args.out.mkdir(parents=True)
    written, removed = [], []
    for path in sorted(p for p in changed if p.endswith(".py")):
        old = git("show", f"{args.commit}:{path}")
        if old.returncode != 0:  # added since the commit
            if path in tracked_now:
                removed.append(installed_path(path, package_dirs))
            continue
        target = args.out / installed_path(path, package_dirs)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(old.stdout)
        written.append(str(target.relative_to(args.out)))
    (args.out / "removed.txt").write_text("".join(p + "\n" for p in removed))
    print(f"{args.out}: {len(written)} files as at {args.commit} ({', '.join(written) or 'none'}); "
          f"{len(removed)} to remove ({', '.join(removed) or 'none'})")


if __name__ == "__main__":
    main()
