"""Every command's outputs, byte for byte, from two versions of the code.

A refactoring that moves code and changes no behaviour must leave every output file and
every printed line identical. This runs a fixed list of commands (every shipped scenario,
every command that writes files or prints results) once with the code of a git revision
(checked out into a temporary worktree) and once with the working tree, each in fresh
processes with its own empty cache folder, and compares the two output trees byte for byte.

Usage::

    python benchmarks/output_identity.py BASE_REV [--quick] [--keep DIR]

Exit 0 when all outputs are identical, 1 with the differing files listed otherwise. Before
the comparison, the two sides' folder names are replaced by placeholders and the wall-clock
fields (:data:`CLOCK_FIELDS`, ``wall 1.2 s``, progress-bar times) are masked; an MCAP log is
compared record by record (every message's topic, times and bytes, every attachment and
metadata record), since its metadata holds the clock; the package version recorded in a
log is masked too (a release moves it). Nothing else is normalized.
"""

from __future__ import annotations

import argparse
import filecmp
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def commands(quick: bool) -> list[tuple[str, list[str]]]:
    """(label, argv after ``veloce``) of every command compared; ``{out}`` is the output
    folder of that command."""
    names = ["pd_ff", "mrac_pd_io", "l1_ff_io"] if quick else _shipped()
    runs = [(f"run-{n}", ["run", n, "--out", "{out}"]) for n in names]
    tools = [
        (
            "run-hardware",
            ["run", "l1_ff_io", "--preset", "hardware", "--duration", "1", "--out", "{out}"],
        ),
        ("run-analytical", ["run", "pd_ff", "--plant", "analytical", "--out", "{out}"]),
        ("replay", ["replay", "{runs}/run-pd_ff/run.mcap", "--out", "{out}"]),
        (
            "replay-json",
            ["replay", "{runs}/run-pd_ff/run.mcap", "--no-plots", "--json", "--out", "{out}"],
        ),
        ("scenarios", ["scenarios", "--json"]),
        ("ik", ["ik", "-0.027", "-0.025", "-0.485", "0.016", "--json"]),
        ("ik-unreachable", ["ik", "0.05", "0.02", "-0.8", "0.3", "--json"]),
        ("fk", ["fk", "0.1", "0.2", "0.3", "0.4"]),
        ("model-check", ["model", "check"]),
        ("dynamics-compare", ["dynamics", "compare", "--out", "{out}"]),
        ("dynamics-bound", ["dynamics", "bound"]),
        ("fractional-bode", ["fractional", "bode", "--out", "{out}"]),
        ("fractional-step", ["fractional", "step"]),
        ("l1-check", ["l1", "check"]),
        ("workspace", ["workspace", "--step", "0.05", "--out", "{out}"]),
        ("identify", ["identify", "{runs}/run-pd_ff/run.mcap", "--out", "{out}", "--json"]),
        ("design-excitation", ["design", "excitation", "--out", "{out}/identification.toml"]),
        (
            "render",
            ["render", "{runs}/run-pd_ff/run.mcap", "--out", "{out}/still.png", "--time", "1"],
        ),
        ("report-quick", ["report", "--quick", "--out", "{out}"]),
    ]
    return runs + tools


def _shipped() -> list[str]:
    out = subprocess.run(
        [sys.executable, "-m", "veloce_mj", "scenarios", "--json"],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    ).stdout
    import json

    return [row["name"] for row in json.loads(out)]


def install(code: Path, target: Path) -> None:
    """Install the project at ``code`` (no dependencies) into the folder ``target``: both
    sides run as installed packages, controllers and shipped data included."""
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "-q",
            "--no-deps",
            "--target",
            str(target),
            str(code),
        ],
        check=True,
    )


def run_all(code: Path, where: Path, quick: bool) -> None:
    """Run every command with the package installed from ``code``, outputs under ``where``."""
    site = where.parent / f"{where.name}-site"
    shutil.rmtree(site, ignore_errors=True)
    install(code, site)
    env = dict(os.environ, PYTHONPATH=str(site), VELOCE_CACHE_DIR=str(where / ".cache"))
    env["MPLCONFIGDIR"] = str(where / ".mpl")
    env.setdefault("MUJOCO_GL", "egl")
    for label, argv in commands(quick):
        out = where / label
        args = [a.format(out=out, runs=where) for a in argv]
        proc = subprocess.run(
            [sys.executable, "-m", "veloce_mj", *args], cwd=where, env=env, capture_output=True
        )
        out.mkdir(parents=True, exist_ok=True)
        (out / "_stdout").write_bytes(_normal(proc.stdout, where, code))
        (out / "_stderr").write_bytes(_normal(proc.stderr, where, code))
        (out / "_rc").write_text(f"{proc.returncode}\n")
        print(f"  {label}: exit {proc.returncode}", flush=True)
    shutil.rmtree(where / ".cache", ignore_errors=True)
    shutil.rmtree(where / ".mpl", ignore_errors=True)


def _normal(text: bytes, where: Path, code: Path) -> bytes:
    site = f"{where.parent / where.name}-site".encode()
    return (
        text.replace(site, b"<site>")
        .replace(str(where).encode(), b"<out>")
        .replace(str(code).encode(), b"<code>")
    )


#: Progress bars print elapsed times and rates: the only printed text that may differ.
PROGRESS_TIMES = re.compile(rb"\d+:\d\d(:\d\d)?|[\d.]+ ?(s/\w+|\w+/s)|\d+(\.\d+)? ?s\b")
#: Fields that hold the wall clock (when a run started, how long it took): masked.
CLOCK_FIELDS = ("wall_time_s", "loop_time_s", "setup_time_s", "started_at", "written_at", "wall_s")
#: Objects whose every value is a duration measured on the wall clock.
CLOCK_OBJECTS = re.compile(rb'"(evaluation_time_s|timing_s)": \{[^}]*\}')
CLOCK_JSON = re.compile(rb'"(' + "|".join(CLOCK_FIELDS).encode() + rb')": [^,}\n]+')
CLOCK_TEXT = re.compile(rb"(wall|in) \d+(\.\d+)? s\b")
TEXT = (".json", ".md", ".toml", ".csv", ".txt", "")


def _sides(path: Path) -> tuple[bytes, bytes]:
    """The side's output folder and its installed package folder, as they appear in text."""
    side = next(p for p in path.parents if p.name in ("base", "new"))
    return str(side).encode(), f"{side}-site".encode()


def _text(path: Path) -> bytes:
    out, site = _sides(path)
    data = path.read_bytes().replace(site, b"<site>").replace(out, b"<out>")
    if path.name == "_stderr":  # progress lines, in the order parallel tasks ended
        lines = PROGRESS_TIMES.sub(b"T", data).splitlines()
        data = b"\n".join(sorted(re.sub(rb"^\[ *\d+/", b"[#/", line) for line in lines))
    data = CLOCK_OBJECTS.sub(rb'"\1": T', CLOCK_JSON.sub(rb'"\1": T', data))
    return CLOCK_TEXT.sub(rb"\1 T s", data)


def _mcap(path: Path) -> object:
    """A log's messages (topic, times, bytes), attachments and metadata, clock masked."""
    from mcap.reader import make_reader

    out, site = _sides(path)
    with open(path, "rb") as f:
        reader = make_reader(f)
        messages = [
            (c.topic, m.log_time, m.publish_time, m.data) for _, c, m in reader.iter_messages()
        ]
        attachments = [(a.name, a.data) for a in reader.iter_attachments()]
        metadata = []
        for record in reader.iter_metadata():
            items = {}
            for key, value in record.metadata.items():
                raw = value.encode().replace(site, b"<site>").replace(out, b"<out>")
                if key in CLOCK_FIELDS or (record.name, key) == ("versions", "veloce-mj"):
                    raw = b"T"  # the clock, and the version this comparison expects to move
                items[key] = CLOCK_JSON.sub(rb'"\1": T', raw)
            metadata.append((record.name, items))
    return messages, attachments, metadata


def _same(a: Path, b: Path) -> bool:
    if a.suffix == ".mcap":
        return _mcap(a) == _mcap(b)
    if a.suffix in TEXT:
        return _text(a) == _text(b)
    return filecmp.cmp(a, b, shallow=False)


def compare(work: Path) -> list[str]:
    """Differing files of the two sides kept in ``work``."""
    return differing(work / "base", work / "new")


def explain(work: Path, name: str) -> list[str]:
    """The normalized lines that differ in one text file of the two sides (a unified diff)."""
    import difflib

    a, b = (_text(work / side / name).decode(errors="replace") for side in ("base", "new"))
    return list(difflib.unified_diff(a.splitlines(), b.splitlines(), lineterm="", n=0))


def differing(a: Path, b: Path) -> list[str]:
    """Relative paths of the files that differ or exist on one side only."""
    found: list[str] = []

    def walk(cmp: filecmp.dircmp[str], prefix: str) -> None:
        found.extend(prefix + n for n in cmp.left_only + cmp.right_only + cmp.funny_files)
        left, right = Path(cmp.left), Path(cmp.right)
        found.extend(prefix + n for n in cmp.common_files if not _same(left / n, right / n))
        for name, sub in cmp.subdirs.items():
            walk(sub, prefix + name + "/")

    walk(filecmp.dircmp(a, b), "")
    return sorted(found)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("base", help="git revision of the reference code")
    parser.add_argument("--quick", action="store_true", help="three scenarios instead of all")
    parser.add_argument(
        "--keep",
        type=Path,
        help="keep both output trees in this folder (a later call reuses its base)",
    )
    args = parser.parse_args()
    work = Path(args.keep or tempfile.mkdtemp(prefix="veloce-identity-"))
    base_code = work / "base-code"
    if not base_code.exists():
        subprocess.run(
            ["git", "worktree", "add", "--detach", str(base_code), args.base], cwd=ROOT, check=True
        )
    try:
        for side, code in (("base", base_code), ("new", ROOT)):
            if side == "base" and (work / "base.done").exists():
                print("base: kept from an earlier call", flush=True)
                continue
            print(f"{side}: {code}", flush=True)
            shutil.rmtree(work / side, ignore_errors=True)
            (work / side).mkdir(parents=True)
            run_all(code, work / side, args.quick)
            if side == "base":
                (work / "base.done").write_text(args.base + "\n")
        diff = differing(work / "base", work / "new")
    finally:
        subprocess.run(
            ["git", "worktree", "remove", "--force", str(base_code)], cwd=ROOT, check=False
        )
    for name in diff:
        print(f"differs: {name}")
    print(f"{len(diff)} differing files" if diff else "all outputs identical")
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main())
