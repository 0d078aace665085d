#!/usr/bin/env python3
"""dtx's include rules (docs/architecture.md), run by ctest as "include rules".

  python3 tests/check_includes.py --source-dir . --graph build/dtx_libraries.json

The graph is written by CMake at configure time (CMakeLists.txt, dtx_stage):
each library's folder, its DEPS and the public headers it owns, and the
exceptions in DTX_PRIVATE_INCLUDE_EXCEPTIONS. The rules:

 1. A library in src/<lib>/ includes its own private headers, the public
    headers (include/dtx/...) and third-party headers, never a header in
    another library's src/ folder, except an internal library's (dtx_stage
    INTERNAL: its folder is its interface, not installed) that it lists in
    DEPS, or where an exception <lib>:<other> says so. An exception no longer used is an error too.
 2. A public header (include/dtx/*.h) includes only the standard library,
    Eigen and other public dtx headers: no tinygltf, draco, OpenMesh, CLI11,
    nlohmann, cholmod or any other third-party header.
 3. Every public header is owned by exactly one library (dtx_stage HEADERS),
    and a library's DEPS are exactly the owners of the public headers that its
    sources and its own public headers include: the CMake dependencies are
    the include graph, and that graph has no cycle. Only dtx/dtx.h, the
    umbrella, is owned by none; it includes every public header and no
    library includes it.

Exit 0 when all hold; otherwise 1, with one line per violation naming the file.
"""

import argparse
import json
import re
import sys
from pathlib import Path

INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^>"]+)[>"]')
SOURCE_SUFFIXES = {".h", ".hpp", ".cpp", ".cc", ".inl"}
UMBRELLA = "dtx.h"

# Rule 2: what a public header may include besides dtx/ headers.
STD_HEADERS = set("""
algorithm any array atomic barrier bit bitset cassert cctype cerrno cfenv cfloat charconv chrono cinttypes
climits clocale cmath codecvt compare complex concepts condition_variable coroutine csetjmp csignal cstdarg
cstddef cstdint cstdio cstdlib cstring ctime cuchar cwchar cwctype deque exception execution expected filesystem
format forward_list fstream functional future initializer_list iomanip ios iosfwd iostream istream iterator
latch limits list locale map memory memory_resource mutex new numbers numeric optional ostream queue random
ranges ratio regex scoped_allocator semaphore set shared_mutex source_location span span sstream stack
stdexcept stop_token streambuf string string_view syncstream system_error thread tuple type_traits typeindex
typeinfo unordered_map unordered_set utility valarray variant vector version
""".split())
PUBLIC_THIRD_PARTY_OK = ("Eigen/",)  # the one public link dependency with headers in the API
KNOWN_THIRD_PARTY = ("tiny_gltf", "tinygltf", "draco", "OpenMesh", "CLI", "nlohmann", "cholmod",
                     "suitesparse", "nanoflann", "xxhash", "png", "catch", "httplib")


def includes(path):
    """(line number, delimiter, name) of each #include in a file."""
    out = []
    for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
        m = INCLUDE.match(line)
        if m:
            out.append((number, m.group(1), m.group(2)))
    return out


def sources(folder):
    return sorted(p for p in folder.rglob("*") if p.is_file() and p.suffix in SOURCE_SUFFIXES)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--source-dir", type=Path, required=True)
    ap.add_argument("--graph", type=Path, required=True, help="dtx_libraries.json from the CMake build folder")
    args = ap.parse_args()
    root = args.source_dir.resolve()
    src, public = root / "src", root / "include"
    graph = json.loads(args.graph.read_text())
    libs = graph["libraries"]
    for lib in libs.values():
        lib["deps"] = [d for d in lib["deps"] if d]
        lib["headers"] = [h for h in lib["headers"] if h]
    exceptions = {}
    for e in graph["exceptions"]:
        if e:
            lib, _, other = e.partition(":")
            exceptions.setdefault(lib, set()).add(other)
    folder_owner = {(root / lib["folder"]).resolve(): name for name, lib in libs.items()}
    errors = []

    def rel(p):
        return p.relative_to(root).as_posix()

    def library_of(p):
        for folder, name in folder_owner.items():
            if folder == p.parent or folder in p.parents:
                return name
        return None

    # Rule 3 (ownership), needed by rule 3 below.
    header_owner = {}
    for name, lib in libs.items():
        for h in lib["headers"]:
            if h in header_owner:
                errors.append(f"include/dtx/{h}: owned by both {header_owner[h]} and {name} (CMakeLists.txt HEADERS)")
            header_owner[h] = name
    public_headers = sorted((public / "dtx").glob("*.h"))
    for p in public_headers:
        if p.name != UMBRELLA and p.name not in header_owner:
            errors.append(f"{rel(p)}: owned by no library: add it to a dtx_stage(... HEADERS) in CMakeLists.txt")
    for h in header_owner:
        if not (public / "dtx" / h).is_file():
            errors.append(f"CMakeLists.txt: {header_owner[h]} lists HEADERS {h}, but include/dtx/{h} does not exist")

    # Rule 1 and the include graph of each library.
    used_exceptions = set()
    included_owners = {name: set() for name in libs}
    for name, lib in libs.items():
        folder = (root / lib["folder"]).resolve()
        own_headers = [public / "dtx" / h for h in lib["headers"]]
        for path in sources(folder) + own_headers:
            for number, delim, inc in includes(path):
                where = f"{rel(path)}:{number}: #include {delim}{inc}{'>' if delim == '<' else delim}"
                if inc.startswith("dtx/"):
                    h = inc[len("dtx/"):]
                    if h == UMBRELLA:
                        errors.append(f"{where}: the umbrella header is for users; include the headers you need")
                    elif h in header_owner:
                        included_owners[name].add(header_owner[h])
                    if (public / inc).is_file():
                        continue
                search = [path.parent] if delim == '"' else []
                search += [public, folder] + [(src / o).resolve() for o in sorted(exceptions.get(name, ()))]
                search += [(root / libs[d]["folder"]).resolve() for d in lib["deps"] if libs.get(d, {}).get("internal")]
                found = next(((d / inc).resolve() for d in search if (d / inc).is_file()), None)
                if found is None:
                    # Not on the library's path: a third-party header, or another
                    # library's private header spelled through src/ (which the
                    # compiler would refuse too; say why).
                    stray = [p for p in [src / inc] + [d / inc for d in src.iterdir() if d.is_dir()] if p.is_file()]
                    if stray:
                        errors.append(f"{where}: {rel(stray[0].resolve())} is private to "
                                      f"{library_of(stray[0].resolve()) or 'src/'}; {name} sees only "
                                      f"{lib['folder']}/ and include/")
                    continue
                owner = library_of(found)
                if src in found.parents and owner != name:
                    if owner in libs and libs[owner].get("internal") and owner in lib["deps"]:
                        included_owners[name].add(owner)  # an internal library's headers, through DEPS
                    elif owner in exceptions.get(name, ()):
                        used_exceptions.add((name, owner))
                    else:
                        errors.append(f"{where}: {rel(found)} is a private header of {owner or 'src/'}; "
                                      f"{name} may include only its own folder and include/dtx "
                                      f"(move shared code to a public header or an internal library)")
    for name, others in exceptions.items():
        for other in others:
            if name not in libs or other not in libs:
                errors.append(f"CMakeLists.txt: DTX_PRIVATE_INCLUDE_EXCEPTIONS names {name}:{other}, not two libraries")
            elif (name, other) not in used_exceptions:
                errors.append(f"CMakeLists.txt: exception {name}:{other} is no longer used; remove it "
                              f"from DTX_PRIVATE_INCLUDE_EXCEPTIONS")

    # Rule 2.
    for p in public_headers:
        for number, delim, inc in includes(p):
            if inc.startswith("dtx/") and (public / inc).is_file():
                continue
            if delim == "<" and (inc in STD_HEADERS or inc.startswith(PUBLIC_THIRD_PARTY_OK)):
                continue
            kind = "a third-party header" if any(k.lower() in inc.lower() for k in KNOWN_THIRD_PARTY) \
                else "not a standard, Eigen or dtx/ header"
            errors.append(f"{rel(p)}:{number}: #include {inc}: {kind}; public headers keep third-party "
                          f"headers in src/")

    # Rule 3: DEPS == include graph, acyclic; the umbrella is complete.
    for name, lib in libs.items():
        wanted = included_owners[name] - {name}
        declared = set(lib["deps"])
        for d in sorted(wanted - declared):
            errors.append(f"CMakeLists.txt: {name} includes public headers of {d} but does not list it in DEPS")
        for d in sorted(declared - wanted):
            errors.append(f"CMakeLists.txt: {name} lists {d} in DEPS but includes none of its public headers")
    state = {}

    def visit(name, trail):
        if state.get(name) == "done":
            return
        if state.get(name) == "active":
            errors.append(f"CMakeLists.txt: dependency cycle {' -> '.join(trail + [name])}")
            return
        state[name] = "active"
        for d in libs[name]["deps"]:
            if d in libs:
                visit(d, trail + [name])
        state[name] = "done"

    for name in libs:
        visit(name, [])
    umbrella = public / "dtx" / UMBRELLA
    if umbrella.is_file():
        listed = {inc[len("dtx/"):] for _, _, inc in includes(umbrella) if inc.startswith("dtx/")}
        for p in public_headers:
            if p.name != UMBRELLA and p.name not in listed:
                errors.append(f"include/dtx/{UMBRELLA}: does not include dtx/{p.name}")
    else:
        errors.append(f"include/dtx/{UMBRELLA}: missing (the umbrella header)")

    for e in errors:
        print(e)
    checked = sum(len(sources((root / lib["folder"]))) for lib in libs.values())
    print(f"include rules: {len(libs)} libraries, {checked} source files, {len(public_headers)} public headers, "
          f"exceptions in use: {', '.join(f'{a}:{b}' for a, b in sorted(used_exceptions)) or 'none'}; "
          f"{len(errors)} violation(s)")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
