"""Record the fingerprints of a run folder's model files in its ``run.yaml``.

    python -m experiments.fingerprint results/ppo/seed0 results/ppo/seed1 ...

A run's ``run.yaml`` records ``files: {name: sha256:...}`` for its models and normalization
statistics; ``agents.LearnedAgent.load`` checks them before reading a file (a pickle runs code as
it loads), so a folder given another run's ``vecnormalize.pkl`` is refused. ``experiments.training.train``
writes them at the end of every run; this command adds them to runs trained before it did
(wpmpc-gym <= 0.5). Run it only on folders whose files you trust: it vouches for them.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agents.learned import FINGERPRINTS  # run.yaml's key of the fingerprints, checked on loading
from wpmpc_gym.files import FileFormatError, file_digest, load_yaml_file, write_atomic


def model_files(run: Path) -> list[Path]:
    """The files of a run that an agent loads: its model zips and normalization statistics."""
    return sorted([*run.glob("*model.zip"), *run.glob("*vecnormalize.pkl")])


def run_fingerprints(run: str | Path) -> dict[str, str]:
    """``{file name: sha256:...}`` of the run folder's model files."""
    return {p.name: file_digest(p) for p in model_files(Path(run))}


def record(run: Path, force: bool = False) -> str:
    """Add the fingerprints to ``run/run.yaml`` (its text kept, one block appended); returns what was done."""
    meta_path = run / "run.yaml"
    meta = load_yaml_file(meta_path)
    if not isinstance(meta, dict):
        raise FileFormatError(f"{str(meta_path)!r} is not a mapping")
    prints = run_fingerprints(run)
    if not prints:
        return "skipped: no model files (*model.zip, *vecnormalize.pkl)"
    old = meta.get(FINGERPRINTS)
    if old == prints:
        return "unchanged"
    if old is not None and not force:
        raise FileFormatError(f"{str(meta_path)!r} already records other fingerprints: the files changed "
                              "since the run wrote them (pass --force to vouch for the new ones)")
    text = meta_path.read_text()
    if old is not None:  # drop the old block (written by this command or the trainer: the last key)
        text = text[: text.index(f"\n{FINGERPRINTS}:") + 1]
    block = f"{FINGERPRINTS}:\n" + "".join(f"  {k}: {v}\n" for k, v in prints.items())
    write_atomic(meta_path, text.rstrip("\n") + "\n" + block)
    return "recorded" if old is None else "replaced"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+", help="run folders (each with a run.yaml)")
    ap.add_argument("--force", action="store_true", help="replace fingerprints that differ")
    args = ap.parse_args(argv)
    for r in args.runs:
        run = Path(r)
        if not (run / "run.yaml").is_file():
            ap.error(f"{r!r} is not a run folder (no run.yaml)")
        try:
            print(f"{r}: {record(run, args.force)}")
        except FileFormatError as exc:
            print(f"wpmpc-fingerprint: {exc}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
