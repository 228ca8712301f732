#!/usr/bin/env python3
"""Checks scripts/runtime-packages.txt against what a built okrobot really loads.

The runtime image (docker/Dockerfile) installs only that list, so a library the binary needs and
the list lacks would make the image start and then fail. This finds every shared library the
binary loads: its DT_NEEDED closure (ldd) plus the libraries it dlopen()s (Cyclone DDS, see
engine/robot/ddsc_loader.cpp), found as soname string constants in the binary's .rodata and as
--dlopen arguments, with their own closure. dpkg's file lists (what `dpkg -S` reads) map each
file to its Debian package.

Fails (exit 1) when a needed package is missing from the list, or when a listed package ships no
library the binary loads (the list stays minimal; a line ending in `# keep` is exempt).
Runs in about a second; needs ldd, ldconfig and dpkg (Debian), nothing else.

Several --list files are read as one list (the image installs scripts/runtime-packages.txt, and
scripts/runtime-packages-torch.txt too when it is built with the torch backend).

usage: check_runtime_packages.py [--list FILE ...] [--dlopen SONAME ...] [--verbose] BINARY
"""
import argparse
import os
import re
import struct
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_LIST = os.path.join(HERE, "..", "..", "scripts", "runtime-packages.txt")
SONAME_RE = re.compile(rb"(?<![A-Za-z0-9_.+-])(lib[A-Za-z0-9_+-]+(?:\.[A-Za-z0-9_+-]+)*\.so(?:\.[A-Za-z0-9_]+)*)\x00")


def read_list(path):
    """Package names in `path` -> {name: keep}; '#' starts a comment, `# keep` exempts a line."""
    packages = {}
    with open(path, encoding="utf-8") as f:
        for line in f:
            body, _, comment = line.partition("#")
            name = body.strip()
            if name:
                packages[name] = comment.strip().startswith("keep")
    return packages


def rodata(binary):
    """The bytes of the ELF64 file's .rodata section (empty if it has none)."""
    with open(binary, "rb") as f:
        data = f.read()
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        raise SystemExit(f"{binary}: not a little-endian ELF64 file")
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQ", data, shoff + i * shentsize) for i in range(shnum)]
    strtab_off, strtab_size = sections[shstrndx][4], sections[shstrndx][5]
    for name_off, _type, _flags, _addr, off, size in sections:
        end = data.index(b"\x00", strtab_off + name_off)
        if data[strtab_off + name_off:end] == b".rodata":
            return data[off:off + size]
    return b""


def ld_cache():
    """soname -> path for this machine's architecture, from `ldconfig -p`."""
    out = subprocess.run(["ldconfig", "-p"], capture_output=True, text=True, check=True).stdout
    cache = {}
    for line in out.splitlines()[1:]:
        m = re.match(r"\s*(\S+) \((.*)\) => (\S+)", line)
        if m and ("x86-64" in m.group(2) or "AArch64" in m.group(2) or "64bit" in m.group(2)):
            cache.setdefault(m.group(1), m.group(3))
    return cache


def ldd(path):
    """The files `path` loads (its whole DT_NEEDED closure); exits naming any that is not found."""
    out = subprocess.run(["ldd", path], capture_output=True, text=True).stdout
    files = []
    for line in out.splitlines():
        if "not found" in line:
            raise SystemExit(f"{path}: {line.strip()} (ldd)")
        m = re.search(r"=> (/\S+)", line) or re.match(r"\s*(/\S+)", line)
        if m:
            files.append(m.group(1))
    return files


def owners(files):
    """file -> Debian package. Reads dpkg's file lists (/var/lib/dpkg/info/*.list, what `dpkg -S`
    searches) once; a file matches as given, as its real path, or with /usr added or removed
    (merged /usr: ldd says /lib/..., a package may ship /usr/lib/...)."""
    spellings = {}
    for f in files:
        for p in {f, os.path.realpath(f)}:
            for q in (p, p[4:] if p.startswith("/usr/") else "/usr" + p):
                spellings.setdefault(q, f)
    result = {}
    info = "/var/lib/dpkg/info"
    for name in sorted(os.listdir(info)):
        if not name.endswith(".list"):
            continue
        with open(os.path.join(info, name), encoding="utf-8", errors="replace") as lst:
            for line in lst:
                f = spellings.get(line.rstrip("\n"))
                if f is not None:
                    result.setdefault(f, name[:-len(".list")].split(":")[0])
    return result


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("binary")
    ap.add_argument("--list", action="append", default=[], help="a package list (default: "
                    "scripts/runtime-packages.txt); several are one list")
    ap.add_argument("--dlopen", action="append", default=[], help="a soname the binary dlopen()s")
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args()

    cache = ld_cache()
    found_in_binary = sorted({m.decode() for m in SONAME_RE.findall(rodata(args.binary))})
    dlopened = sorted(set(args.dlopen) | {s for s in found_in_binary if s in cache})
    for soname in args.dlopen:
        if soname not in cache:
            raise SystemExit(f"dlopen()ed {soname} is not installed (ldconfig -p does not list it)")
    files = {f: "linked" for f in ldd(args.binary)}
    for soname in dlopened:
        files.setdefault(cache[soname], f"dlopen {soname}")
        for f in ldd(cache[soname]):
            files.setdefault(f, f"via {soname}")
    # The dynamic loader and vDSO-less entries belong to libc6 like the rest.
    package_of = owners(sorted(files))
    unowned = sorted(f for f in files if f not in package_of)
    if unowned:
        raise SystemExit("no Debian package owns: " + ", ".join(unowned))

    needed = {}
    for f, why in files.items():
        needed.setdefault(package_of[f], []).append((f, why))
    lists = args.list or [DEFAULT_LIST]
    listed = {}
    for path in lists:
        listed.update(read_list(path))
    named = " + ".join(os.path.relpath(p) for p in lists)
    missing = sorted(set(needed) - set(listed))
    unused = sorted(p for p, keep in listed.items() if p not in needed and not keep)

    if args.verbose or missing or unused:
        print(f"{args.binary}: {len(files)} shared libraries from {len(needed)} packages; "
              f"dlopen()ed: {', '.join(dlopened) or 'none'}")
        for pkg in sorted(needed):
            mark = "  " if pkg in listed else "- "
            print(f"{mark}{pkg}: " + ", ".join(f"{os.path.basename(f)} ({why})" for f, why in sorted(needed[pkg])))
    status = 0
    if missing:
        print(f"FAIL: {named} lacks packages the binary needs: {' '.join(missing)}")
        status = 1
    if unused:
        print(f"FAIL: {named} lists packages the binary does not load "
              f"(remove them, or end the line with '# keep' and say why): {' '.join(unused)}")
        status = 1
    if status == 0:
        print(f"ok: {len(needed)} packages in {named} cover the {len(files)} shared "
              f"libraries {os.path.basename(args.binary)} loads (dlopen: {', '.join(dlopened) or 'none'})")
    return status


if __name__ == "__main__":
    sys.exit(main())
