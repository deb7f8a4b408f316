"""The compiled kernel's libraries in flap_addon/flight/kernel (`make kernel`; `make test`
builds them first) are what each platform's loader takes, and what this checkout builds.

Each is read with struct alone, from the tables its platform's loader reads (no readelf,
objdump or otool: the tests run wherever Python does): the file format, word size, kind and
CPU of a shared library for its platform; every function compiled_aero.Kernel looks up
(compiled_aero.EXPORTS) exported; and nothing of MuJoCo's among the libraries it needs
loaded with it: the kernel only reads mjModel and mjData fields (aero_kernel.c), so it loads
beside whatever MuJoCo library the process has, Blender's bundled wheel's or another. The
libraries it does need include the C library's, which shows that table was read.
"""

import hashlib
import struct
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from flap_addon.flight.compiled_aero import EXPORTS, SUFFIXES, library_path

ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Library:
    kind: tuple[object, ...]  # the header's format, word size, kind of file and CPU
    exports: frozenset[str]  # the C functions it defines for others to call
    needs: tuple[str, ...]  # the libraries the loader must load with it


def _string(data: bytes, at: int) -> str:
    return data[at:data.index(b"\0", at)].decode()


# ELF (System V ABI, gABI): the dynamic section and symbol table as the sections name them.
ELFCLASS64, ELFDATA2LSB, ET_DYN, EM_X86_64 = 2, 1, 3, 62
SHT_DYNAMIC, SHT_DYNSYM, DT_NULL, DT_NEEDED = 6, 11, 0, 1
STB_GLOBAL, STB_WEAK, STT_FUNC, STV_DEFAULT, SHN_UNDEF = 1, 2, 2, 0, 0


def read_elf(data: bytes) -> Library:
    if data[:4] != b"\x7fELF":
        raise ValueError("not an ELF file")
    e_type, e_machine = struct.unpack_from("<HH", data, 16)
    (e_shoff,) = struct.unpack_from("<Q", data, 40)
    e_shentsize, e_shnum = struct.unpack_from("<HH", data, 58)
    # sh_type, sh_offset, sh_size, sh_link of each section header
    sections = [(fields[1], fields[4], fields[5], fields[6]) for fields in
                (struct.unpack_from("<IIQQQQIIQQ", data, e_shoff + i * e_shentsize) for i in range(e_shnum))]
    exports, needs = set(), []
    for kind, offset, size, link in sections:
        strings = sections[link][1]
        if kind == SHT_DYNSYM:
            for at in range(offset, offset + size, 24):
                st_name, st_info, st_other, st_shndx = struct.unpack_from("<IBBH", data, at)
                if (st_info >> 4 in (STB_GLOBAL, STB_WEAK) and st_info & 0xF == STT_FUNC
                        and st_other & 3 == STV_DEFAULT and st_shndx != SHN_UNDEF):
                    exports.add(_string(data, strings + st_name))
        if kind == SHT_DYNAMIC:
            for at in range(offset, offset + size, 16):
                tag, value = struct.unpack_from("<qQ", data, at)
                if tag == DT_NULL:
                    break
                if tag == DT_NEEDED:
                    needs.append(_string(data, strings + value))
    return Library(("ELF", data[4], data[5], e_type, e_machine), frozenset(exports), tuple(needs))


# PE/COFF (Microsoft's PE format): the export and import directories of a PE32+ image.
PE32_PLUS, IMAGE_FILE_MACHINE_AMD64, IMAGE_FILE_DLL = 0x20B, 0x8664, 0x2000
EXPORT_DIRECTORY, IMPORT_DIRECTORY = 0, 1


def read_pe(data: bytes) -> Library:
    if data[:2] != b"MZ":
        raise ValueError("not a PE file")
    (pe,) = struct.unpack_from("<I", data, 0x3C)
    if data[pe:pe + 4] != b"PE\0\0":
        raise ValueError("not a PE file")
    machine, section_count = struct.unpack_from("<HH", data, pe + 4)
    optional_size, characteristics = struct.unpack_from("<HH", data, pe + 20)
    optional = pe + 24
    (magic,) = struct.unpack_from("<H", data, optional)
    # PE32+: NumberOfRvaAndSizes at 108, the data directories (address, size) from 112
    (directory_count,) = struct.unpack_from("<I", data, optional + 108)
    directories = [struct.unpack_from("<II", data, optional + 112 + 8 * i) for i in range(directory_count)]
    # VirtualSize, VirtualAddress, SizeOfRawData, PointerToRawData of each section
    sections = [struct.unpack_from("<IIII", data, optional + optional_size + 40 * i + 8)
                for i in range(section_count)]

    def offset(rva: int) -> int:
        for virtual_size, address, raw_size, raw in sections:
            if address <= rva < address + max(virtual_size, raw_size):
                return raw + rva - address
        raise ValueError(f"RVA {rva:#x} is in no section")

    exports = set()
    if export := directories[EXPORT_DIRECTORY][0]:
        name_count, _functions, names = struct.unpack_from("<III", data, offset(export) + 24)
        for i in range(name_count):
            (name,) = struct.unpack_from("<I", data, offset(names) + 4 * i)
            exports.add(_string(data, offset(name)))
    needs = []
    if imports := directories[IMPORT_DIRECTORY][0]:
        at = offset(imports)
        while any(descriptor := struct.unpack_from("<IIIII", data, at)):  # a zeroed one ends them
            needs.append(_string(data, offset(descriptor[3])))
            at += 20
    return Library(("PE", magic, machine, bool(characteristics & IMAGE_FILE_DLL)), frozenset(exports), tuple(needs))


# Mach-O (Apple's <mach-o/loader.h>, <mach-o/nlist.h>): LC_SYMTAB and the dylib load commands.
MH_MAGIC_64, CPU_TYPE_ARM64, MH_DYLIB = 0xFEEDFACF, 0x0100000C, 6
LC_SYMTAB = 0x2
LC_LOAD_DYLIBS = {0xC: "LC_LOAD_DYLIB", 0x80000018: "LC_LOAD_WEAK_DYLIB", 0x8000001F: "LC_REEXPORT_DYLIB",
                  0x20: "LC_LAZY_LOAD_DYLIB", 0x80000023: "LC_LOAD_UPWARD_DYLIB"}
N_STAB, N_TYPE, N_EXT, N_SECT = 0xE0, 0x0E, 0x01, 0x0E


def read_macho(data: bytes) -> Library:
    magic, cputype, _subtype, filetype, command_count = struct.unpack_from("<IIIII", data, 0)
    if magic != MH_MAGIC_64:
        raise ValueError("not a 64-bit little-endian Mach-O file")
    exports, needs = set(), []
    at = 32  # after mach_header_64
    for _ in range(command_count):
        command, size = struct.unpack_from("<II", data, at)
        if command == LC_SYMTAB:
            symbols, symbol_count, strings, _strings_size = struct.unpack_from("<IIII", data, at + 8)
            for entry in range(symbols, symbols + 16 * symbol_count, 16):  # nlist_64
                n_strx, n_type = struct.unpack_from("<IB", data, entry)
                name = _string(data, strings + n_strx)
                # external and defined in a section; C names carry a leading underscore
                if not n_type & N_STAB and n_type & N_EXT and n_type & N_TYPE == N_SECT and name.startswith("_"):
                    exports.add(name[1:])
        if command in LC_LOAD_DYLIBS:
            (name,) = struct.unpack_from("<I", data, at + 8)
            needs.append(_string(data, at + name))
        at += size
    return Library(("Mach-O", magic, cputype, filetype), frozenset(exports), tuple(needs))


READERS = {"linux-x64": read_elf, "windows-x64": read_pe, "macos-arm64": read_macho}
KINDS = {"linux-x64": ("ELF", ELFCLASS64, ELFDATA2LSB, ET_DYN, EM_X86_64),
         "windows-x64": ("PE", PE32_PLUS, IMAGE_FILE_MACHINE_AMD64, True),
         "macos-arm64": ("Mach-O", MH_MAGIC_64, CPU_TYPE_ARM64, MH_DYLIB)}
C_LIBRARIES = {"linux-x64": "libc.so.6", "windows-x64": "KERNEL32.dll", "macos-arm64": "/usr/lib/libSystem.B.dylib"}


def read(platform: str) -> Library:
    path = library_path(platform)
    assert path.is_file(), f"{path.name} is not built: run `make kernel`"
    return READERS[platform](path.read_bytes())


def test_every_platform_is_read():
    assert READERS.keys() == KINDS.keys() == C_LIBRARIES.keys() == SUFFIXES.keys()


@pytest.mark.parametrize("platform", SUFFIXES)
def test_library_is_a_shared_library_for_its_platform(platform):
    assert read(platform).kind == KINDS[platform]


@pytest.mark.parametrize("platform", SUFFIXES)
def test_library_exports_what_the_loader_looks_up(platform):
    assert sorted(set(EXPORTS) - read(platform).exports) == []


@pytest.mark.parametrize("platform", SUFFIXES)
def test_library_needs_nothing_of_mujoco(platform):
    needs = read(platform).needs
    assert C_LIBRARIES[platform] in needs
    assert [name for name in needs if "mujoco" in name.lower()] == []


def _digests(paths):
    return {path.name: hashlib.sha256(path.read_bytes()).hexdigest() for path in paths}


def test_the_build_is_reproducible_and_made_these_libraries(tmp_path):
    """tools/build_kernel.py --check builds every library three times, to the same bytes, and
    those are the checkout's (a kernel changed since `make kernel` fails here)."""
    command = [sys.executable, str(ROOT / "tools" / "build_kernel.py"), "--check", "--out", str(tmp_path)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stdout + result.stderr
    assert _digests(tmp_path.iterdir()) == _digests(map(library_path, SUFFIXES))
