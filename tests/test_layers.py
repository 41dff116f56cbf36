"""The layers of the house, read from the include lines: a program folder
(apps/<name>, tools/<name>) includes only its own files and the libraries below
it (include/, src/, drivers/) — never another program folder's files.

Run by ctest; exit 0 when every include line holds, else one line per offence."""
import os
import re
import sys

SOURCE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CODE = (".cpp", ".hpp", ".h", ".cc")
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)
SKIP = {".git", ".venv", "build", "out"}


def walk(top):
    for root, dirs, files in os.walk(top):
        dirs[:] = [d for d in dirs if d not in SKIP and not d.startswith("build-")]
        for f in files:
            if f.endswith(CODE):
                yield os.path.join(root, f)


def program_folder(path):
    """apps/<name> or tools/<name> holding path, or None."""
    rel = os.path.relpath(path, SOURCE).split(os.sep)
    return os.path.join(rel[0], rel[1]) if len(rel) > 2 and rel[0] in ("apps", "tools") else None


def main():
    files = [f for top in ("include", "src", "drivers", "apps", "tools") for f in walk(os.path.join(SOURCE, top))]
    offences = []
    for f in files:
        own = program_folder(f)
        if own is None:
            continue
        for name in INCLUDE.findall(open(f, encoding="utf-8", errors="replace").read()):
            providers = [g for g in files if g.endswith(os.sep + name.replace("/", os.sep))]
            if not providers:
                continue  # generated (MAVLink headers) or a system header in quotes
            if any(program_folder(g) == own for g in providers):
                continue
            if all(program_folder(g) is not None for g in providers):
                where = sorted({program_folder(g) for g in providers})
                offences.append(f"{os.path.relpath(f, SOURCE)}: includes \"{name}\" from {', '.join(where)}")
    for o in offences:
        print(o)
    print(f"{len(offences)} include lines cross program folders" if offences else
          f"every include line of apps/ and tools/ stays in its folder or the libraries ({len(files)} files)")
    return 1 if offences else 0


if __name__ == "__main__":
    sys.exit(main())
