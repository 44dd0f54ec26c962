#!/usr/bin/python3
"""Checks that the hot loops the speed figures rest on are vectorised by the compiler.

    /usr/bin/python3 tools/check_vectorised.py BUILD_DIR

Recompiles (to /dev/null) the translation units named below with the build's own
command from BUILD_DIR/compile_commands.json plus GCC's -fopt-info-vec-optimized,
and requires a "loop vectorized" report on each loop's line. The loops are found
by a marker comment in the source ("vectorised loop: NAME") on the line before
the `for`. Exit 0 when every loop is vectorised, 1 with the list of those that are
not, 77 (ctest: skipped) for a compiler other than GCC (ctest only adds it for GCC) or no compile_commands.json.
docs/physics.md, "How the pair kernel runs".
"""
import json
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
# (translation unit, source file holding the loop, loop name)
LOOPS = [
    ("src/contact/laws/linear.cpp", "src/contact/contact_kernel.hpp", "law_chunk"),
    ("src/contact/laws/hertz_mindlin.cpp", "src/contact/contact_kernel.hpp", "law_chunk"),
    ("src/engine/simulation.cpp", "src/engine/simulation.cpp", "kick_drift_sweep"),
]


def loop_line(source, name):
    lines = (ROOT / source).read_text().splitlines()
    for k, line in enumerate(lines):
        if f"vectorised loop: {name}" in line:
            for m in range(k + 1, min(k + 4, len(lines))):
                if lines[m].lstrip().startswith("for ("):
                    return m + 1
    raise SystemExit(f"check_vectorised: no marker 'vectorised loop: {name}' before a for loop in {source}")


def main():
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    commands = pathlib.Path(sys.argv[1]) / "compile_commands.json"
    if not commands.exists():
        print(f"check_vectorised: skipped, no {commands}")
        return 77
    entries = {pathlib.Path(e["file"]).resolve(): e for e in json.loads(commands.read_text())}
    failures = []
    for unit, source, name in LOOPS:
        entry = entries.get((ROOT / unit).resolve())
        if entry is None:
            raise SystemExit(f"check_vectorised: {unit} is not in {commands}")
        command = entry["command"]
        if unit == LOOPS[0][0]:  # the compiler, once: -fopt-info is GCC's
            version = subprocess.run([command.split()[0], "--version"], capture_output=True,
                                     text=True).stdout
            if "Free Software Foundation" not in version:
                print("check_vectorised: skipped, not GCC")
                return 77
        command = re.sub(r"\s-o\s+\S+", " -o /dev/null", command)
        run = subprocess.run(command + " -fopt-info-vec-optimized", shell=True, cwd=entry["directory"],
                             capture_output=True, text=True)
        if run.returncode != 0:
            raise SystemExit(f"check_vectorised: compiling {unit} failed:\n{run.stderr}")
        line = loop_line(source, name)
        pattern = re.compile(re.escape(source.split("/")[-1]) + rf":{line}:\d+: optimized: loop vectorized")
        if pattern.search(run.stderr):
            print(f"check_vectorised: {name} ({source}:{line}) vectorised in {unit}")
        else:
            failures.append(f"{name} ({source}:{line}) in {unit}")
    if failures:
        print("check_vectorised: NOT vectorised (the speed figures of docs/benchmarks.md assume they are):")
        for f in failures:
            print("  " + f)
        print("  see docs/physics.md, 'How the pair kernel runs', for what keeps a loop scalar")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
